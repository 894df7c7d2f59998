"""The one device lifecycle: DISCONNECTED -> connect -> INACTIVE -> activate -> ACTIVE, and back.

Reads are allowed once connected, motion only once activated (the ros2_control INACTIVE/ACTIVE split).
Backends inherit :class:`Lifecycle` for the bookkeeping and override the ``_on_*`` hooks; the Protocols
in :mod:`gws.hal.protocols` do not require the inheritance.
"""

from __future__ import annotations

from enum import Enum
from types import TracebackType

from gws.hal.errors import NotActivated, NotConnected


class DeviceState(Enum):
    DISCONNECTED = "disconnected"
    INACTIVE = "inactive"
    ACTIVE = "active"


class Lifecycle:
    """State bookkeeping shared by every backend. ``name`` appears in every error message."""

    name: str = "device"

    def __init__(self, name: str | None = None) -> None:
        if name is not None:
            self.name = name
        self._state = DeviceState.DISCONNECTED

    # --- the lifecycle -------------------------------------------------------------------------------
    @property
    def state(self) -> DeviceState:
        return self._state

    @property
    def is_connected(self) -> bool:
        return self._state is not DeviceState.DISCONNECTED

    @property
    def is_active(self) -> bool:
        return self._state is DeviceState.ACTIVE

    def connect(self) -> None:
        if self._state is DeviceState.DISCONNECTED:
            self._on_connect()
            self._state = DeviceState.INACTIVE

    def activate(self) -> None:
        self.require_connected()
        if self._state is DeviceState.INACTIVE:
            self._on_activate()
            self._state = DeviceState.ACTIVE

    def deactivate(self) -> None:
        if self._state is DeviceState.ACTIVE:
            try:
                self._on_deactivate()
            finally:
                self._state = DeviceState.INACTIVE

    def disconnect(self) -> None:
        if self._state is DeviceState.DISCONNECTED:
            return
        try:
            self.deactivate()
        finally:
            try:
                self._on_disconnect()
            finally:
                self._state = DeviceState.DISCONNECTED

    def __enter__(self):  # noqa: ANN204 - returns the concrete backend
        self.connect()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.disconnect()

    # --- guards ----------------------------------------------------------------------------------------
    def require_connected(self) -> None:
        if self._state is DeviceState.DISCONNECTED:
            raise NotConnected("not connected: call connect() first", device=self.name)

    def require_active(self) -> None:
        self.require_connected()
        if self._state is not DeviceState.ACTIVE:
            raise NotActivated("not activated: call activate() before commanding motion", device=self.name)

    # --- hooks for backends ----------------------------------------------------------------------------
    def _on_connect(self) -> None:
        pass

    def _on_activate(self) -> None:
        pass

    def _on_deactivate(self) -> None:
        pass

    def _on_disconnect(self) -> None:
        pass
