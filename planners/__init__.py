"""Touch localization, grasp sampling and motion planning (no backend or app imports)."""
