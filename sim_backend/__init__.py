"""pybullet implementation of the HAL Protocols: world, gripper, sensors, wrist, camera, objects."""

from gws.config.quiet import import_quietly

import_quietly("pybullet")  # its build banner stays off the terminal (gws.config.quiet)
