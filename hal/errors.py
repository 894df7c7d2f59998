"""The one exception tree of the hardware abstraction layer.

Every backend converts its library's errors (pymodbus, pyserial, pybullet, roslibpy) into these at its
transport boundary, chained with ``raise ... from e``, so the tree's safe-stop branch needs to know only
:class:`HalError`.
"""

from __future__ import annotations


class HalError(Exception):
    """Base of every device error. ``device`` names the device that raised it."""

    def __init__(self, message: str, *, device: str = "") -> None:
        super().__init__(f"{device}: {message}" if device else message)
        self.device = device


class DeviceConnectionError(HalError):
    """The device cannot be reached, or the link dropped."""


class DeviceTimeout(HalError):
    """A wait for the device ran past its deadline."""


class NotConnected(HalError):
    """A read or command was issued before ``connect()`` or after ``disconnect()``."""


class NotActivated(HalError):
    """A motion command was issued to a device that is connected but not activated."""


class DeviceFault(HalError):
    """The device reports a fault. ``code`` is the device's own code (e.g. the Robotiq gFLT byte)."""

    def __init__(self, message: str, *, device: str = "", code: int = 0, reset_required: bool = False) -> None:
        super().__init__(message, device=device)
        self.code = code
        self.reset_required = reset_required


class MotionError(HalError):
    """A commanded motion is not allowed or cannot be completed: outside the workspace or safety limits,
    blocked by the table or the box walls, or unreachable."""
