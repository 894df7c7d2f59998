"""gws: grasping an unknown object with fingertip force sensing alone.

Sub-packages, in layers (each imports only from those above it in this list; ``tests/test_layers.py``):
``config`` (schema machinery, shared sections), ``description`` (the 3F hand and the Fetch as numbers and
URDF text), ``hal`` (device Protocols, types, errors, limits, real backends, emulators), ``skills`` (the
grasp interaction, release and probe line as tickable state machines; the decision Protocols),
``planners`` (particle filter, scan and grasp planning, kinematics, motion planning, baselines),
``sim_backend`` / ``behaviors`` / ``models`` (pybullet simulation, py_trees leaves, torch models),
``data`` (HDF5 records, datasets, the collection plan) and ``app`` (config root, assembly, commands).
"""

__version__ = "0.1.0"
