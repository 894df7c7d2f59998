"""pybullet implementation of the HAL Protocols: world, gripper, sensors, wrist, camera, objects."""
