"""py_trees behaviours of the grasping pipeline."""
