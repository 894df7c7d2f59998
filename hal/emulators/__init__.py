"""Emulators of the real devices that speak their documented protocols, for tests and dry runs."""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable


def serve_until_stopped(*closers: Callable[[], None]) -> int:
    """Blocks a standalone emulator's main thread until Ctrl-C or SIGTERM, then runs ``closers``; 0."""
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        for close in closers:
            close()
    return 0
