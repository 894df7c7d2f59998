"""Touch localization, grasp sampling and motion planning (no backend or app imports)."""

from gws.config.quiet import import_quietly

import_quietly("pybullet")  # its build banner stays off the terminal (gws.config.quiet)
