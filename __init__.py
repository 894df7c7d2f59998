"""gws: grasping an unknown object with fingertip force sensing alone.

Sub-packages: ``app`` (commands, config, wiring), ``behaviors`` (py_trees leaves), ``hal`` (device
Protocols, errors, real backends), ``sim_backend`` (pybullet implementation of the same Protocols),
``planners`` (particle filter, grasp samplers, motion planning) and ``models`` (torch nets).
"""

__version__ = "0.1.0"
