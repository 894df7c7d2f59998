"""What C libraries print on their own: kept off the terminal, everything else passed through.

pybullet writes its build banner (``pybullet build time: ...``) to file descriptor 2 when it is imported,
and ``argv[0]=`` to file descriptor 1 (through C's buffered stdio) on every ``connect``. Python's
``sys.stdout`` never sees either, so only a redirection of the descriptors themselves keeps them off.
:func:`quiet_c_output` points fds 1 and 2 at temporary files for the duration, flushes C's stdio
buffers before putting them back (else the buffered ``argv[0]=`` would come out later, at exit), and
writes back every captured line that is not one of :data:`NOISE`, to where it was going. When the code
inside raises, everything captured is written back: an error's text is never lost.

In the lowest layer so that every layer that loads pybullet (the planners' collision checker, the
simulator) silences it the one way."""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import tempfile
from collections.abc import Iterator

NOISE = (b"pybullet build time:", b"argv[0]=")
"""Line prefixes dropped from what C code printed; every other line is passed through."""


def _libc_fflush() -> None:
    """Flushes every C stdio stream (``fflush(NULL)``); nothing where there is no C library to ask."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # pragma: no cover - no libc (not on Linux or macOS)
        pass


def _open_fd(fd: int) -> bool:
    try:
        os.fstat(fd)
        return True
    except OSError:
        return False


@contextlib.contextmanager
def quiet_c_output(noise: tuple[bytes, ...] = NOISE) -> Iterator[None]:
    """Inside: what anything writes to fds 1 and 2 is captured; after: the lines not starting with one of
    ``noise`` are written back to their descriptor (all of them if the block raised)."""
    fds = [fd for fd in (1, 2) if _open_fd(fd)]
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    _libc_fflush()
    saved: dict[int, tuple[int, tempfile._TemporaryFileWrapper]] = {}
    failed = False
    try:
        for fd in fds:
            capture = tempfile.TemporaryFile()  # noqa: SIM115 - closed below, after it is read back
            saved[fd] = (os.dup(fd), capture)
            os.dup2(capture.fileno(), fd)
        yield
    except BaseException:
        failed = True
        raise
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        _libc_fflush()
        for fd, (old, capture) in saved.items():
            os.dup2(old, fd)
            os.close(old)
            capture.seek(0)
            kept = [line for line in capture.read().splitlines(keepends=True)
                    if failed or not line.lstrip().startswith(noise)]
            capture.close()
            data = b"".join(kept)
            while data:
                data = data[os.write(fd, data):]


def import_quietly(module: str) -> None:
    """Imports ``module`` (if it is installed and not imported yet) inside :func:`quiet_c_output`."""
    if module in sys.modules:
        return
    import importlib
    import importlib.util

    try:
        found = importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        found = False
    if found:
        with quiet_c_output():
            importlib.import_module(module)
