"""Off a terminal the commands print one line per message, however long (rich would wrap at 80 columns)."""

from __future__ import annotations

import contextlib
import os
import pty
import subprocess
import sys
from pathlib import Path

from gws.app.console import make_console


def test_a_long_error_stays_on_one_line_through_a_pipe(tmp_path: Path) -> None:
    folder = tmp_path / ("a-folder-with-a-long-name-so-the-message-passes-eighty-columns-" * 2)
    folder.mkdir()
    (folder / "junk.h5").write_bytes(b"this is not HDF5")
    out = subprocess.run([sys.executable, "-m", "gws.app.data_cli", "info", str(folder)], capture_output=True,
                         text=True, timeout=120)
    lines = [line for line in (out.stdout + out.stderr).splitlines() if line.strip()]
    damaged = [line for line in lines if "junk.h5" in line]
    assert len(damaged) == 1, lines  # the path and the reason on the line that names the file
    assert "not a readable HDF5 file" in damaged[0] and str(folder / "junk.h5") in damaged[0]
    assert len(damaged[0]) > 160


def test_the_console_wraps_only_on_a_terminal() -> None:
    assert make_console().soft_wrap  # pytest's stdout is no terminal
    assert make_console(stderr=True).soft_wrap
    primary, secondary = pty.openpty()  # a real terminal on stdout and stderr: stdout wraps, stderr not
    try:
        code = ("from gws.app.console import make_console; "
                "print(make_console().soft_wrap, make_console(stderr=True).soft_wrap)")
        proc = subprocess.run([sys.executable, "-c", code], stdout=secondary, stderr=secondary, timeout=120)
        os.close(secondary)
        assert proc.returncode == 0
        out = b""
        with contextlib.suppress(OSError):  # the terminal's end reads EIO once the child is gone
            while chunk := os.read(primary, 1024):
                out += chunk
    finally:
        os.close(primary)
    assert out.decode().split() == ["False", "True"]
