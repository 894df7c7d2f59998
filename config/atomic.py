"""Files written whole or not at all: a temporary file beside the target, renamed over it at the end.

In the lowest layer so that every layer writes files the one way (records, datasets, checkpoints, reports)."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """Yields a temporary path in ``path``'s folder; when the block ends normally it replaces ``path``
    (an atomic rename), when it raises the temporary file is removed and ``path`` is left as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; the result gets the usual permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path: str | Path, data: Any) -> Path:
    """``data`` as indented JSON in ``path``, atomically."""
    with replacing(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2))
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    """``text`` in ``path``, atomically."""
    with replacing(path) as tmp:
        tmp.write_text(text)
    return Path(path)
