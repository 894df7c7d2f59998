"""Blocking helpers over the non-blocking Protocols. Every wait has a deadline and raises on expiry."""

from __future__ import annotations

from collections.abc import Callable

from gws.hal.errors import DeviceTimeout
from gws.hal.protocols import Clock


def wait_until(clock: Clock, done: Callable[[], bool], timeout: float, *, what: str, device: str = "",
               period: float = 0.01, message: str = "") -> None:
    """Polls ``done`` every ``period`` seconds of ``clock`` time until it is true.

    Raises :class:`DeviceTimeout` when ``timeout`` seconds pass first: "``what`` did not finish within
    T s", or ``message`` when given (its ``{timeout}`` is filled in, e.g. "no reply within {timeout}")."""
    deadline = clock.now() + timeout
    while not done():
        if clock.now() >= deadline:
            text = message.format(timeout=f"{timeout:.2f} s") if message else \
                f"{what} did not finish within {timeout:.2f} s"
            raise DeviceTimeout(text, device=device)
        clock.sleep(period)
