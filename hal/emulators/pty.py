"""Pseudo-terminals for the emulators: a raw pty whose slave end a driver opens like a serial port, and a
null-modem cable of two ptys (what ``socat pty,raw pty,raw`` makes) for a server that itself needs a port name.

The slave end is put in raw mode at once and kept open by the emulator: in the default (cooked) mode the
line discipline would echo bytes back and translate CR/LF before a driver has opened the port, and keeping
it open makes the settings stick. Closing the master is an unplug: the driver's next read fails with EIO.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import tty
from pathlib import Path


class RawPty:
    """One pty: ``master`` (non-blocking fd) for the emulator, ``path`` (the slave device) for the driver.

    ``link`` makes a symbolic link to the slave at that path (a stable name such as ``/tmp/gws-daq-a``
    instead of ``/dev/pts/N``), removed again by :meth:`close`."""

    def __init__(self, link: str | Path | None = None) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self._slave)
        self.link: Path | None = None
        if link is not None:
            self.link = Path(link)
            with contextlib.suppress(FileNotFoundError):
                self.link.unlink()
            self.link.symlink_to(self.path)
        self.closed = False

    @property
    def name(self) -> str:
        """What a driver opens: the link if there is one, else the slave device."""
        return str(self.link) if self.link is not None else self.path

    def read(self, n: int = 4096) -> bytes:
        """What the driver wrote, without blocking (b"" when nothing is waiting)."""
        if self.closed:
            return b""
        try:
            return os.read(self.master, n)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:  # EIO: nobody has the slave open any more
            return b""

    def write(self, data: bytes) -> int:
        """Writes without blocking; returns how many bytes went in (fewer when the pty's buffer is full)."""
        if self.closed or not data:
            return 0
        try:
            return os.write(self.master, data)
        except (BlockingIOError, InterruptedError):
            return 0

    def close(self) -> None:
        """Unplugs: closes both ends (the driver's reads then fail) and removes the link."""
        if self.closed:
            return
        self.closed = True
        for fd in (self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        if self.link is not None:
            with contextlib.suppress(FileNotFoundError):
                if self.link.is_symlink() and os.readlink(self.link) == self.path:
                    self.link.unlink()


class NullModem:
    """Two raw ptys joined by a relay thread: whatever is written to one slave can be read from the other.

    ``a.path`` is for the server (it opens the port by name), ``b.name`` for the driver."""

    def __init__(self, link: str | Path | None = None) -> None:
        self.a = RawPty()
        self.b = RawPty(link)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._relay, name="null-modem", daemon=True)
        self._thread.start()

    def _relay(self) -> None:
        pending = {self.a.master: bytearray(), self.b.master: bytearray()}  # bytes waiting to go out on that fd
        other = {self.a.master: self.b.master, self.b.master: self.a.master}
        while not self._stop.is_set():
            writers = [fd for fd, buf in pending.items() if buf]
            try:
                readable, writable, _ = select.select(list(other), writers, [], 0.05)
            except (OSError, ValueError):
                return  # closed under us
            for fd in readable:
                try:
                    data = os.read(fd, 4096)
                except (BlockingIOError, InterruptedError):
                    continue
                except OSError:
                    data = b""
                if data:
                    pending[other[fd]] += data
            for fd in writable:
                buf = pending[fd]
                try:
                    n = os.write(fd, buf)
                except (BlockingIOError, InterruptedError):
                    continue
                except OSError:
                    return
                del buf[:n]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.a.close()
        self.b.close()
