"""Writing generated URDF text to files that the simulator and the planners load."""

from __future__ import annotations

import hashlib
import tempfile
from pathlib import Path


def cached_urdf(text: str, stem: str, cache_dir: str | Path | None = None) -> Path:
    """Writes a generated URDF once per content to ``cache_dir`` (default: the temp dir) as
    ``<stem>_<digest>.urdf`` (temporary file, then rename) and returns its path."""
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    folder = Path(cache_dir) if cache_dir is not None else Path(tempfile.gettempdir()) / "gws_sim"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{stem}_{digest}.urdf"
    if not path.exists():
        tmp = path.with_suffix(f".{id(text)}.tmp")
        tmp.write_text(text)
        tmp.replace(path)
    return path
