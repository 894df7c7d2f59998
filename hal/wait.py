"""Blocking helpers over the non-blocking Protocols. Every wait has a deadline and raises on expiry."""

from __future__ import annotations

from collections.abc import Callable

from gws.hal.errors import DeviceTimeout
from gws.hal.protocols import Clock


def wait_until(clock: Clock, done: Callable[[], bool], timeout: float, *, what: str, device: str = "",
               period: float = 0.01) -> None:
    """Polls ``done`` every ``period`` seconds of ``clock`` time until it is true.

    Raises :class:`DeviceTimeout` naming ``what`` when ``timeout`` seconds pass first."""
    deadline = clock.now() + timeout
    while not done():
        if clock.now() >= deadline:
            raise DeviceTimeout(f"{what} did not finish within {timeout:.2f} s", device=device)
        clock.sleep(period)
