"""Robotiq 3-Finger Adaptive Gripper over Modbus TCP/RTU: codec, transport, device."""
