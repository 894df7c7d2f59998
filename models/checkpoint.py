"""Model checkpoints without pickle: tensors in safetensors, metadata as JSON beside them.

A checkpoint is a folder::

    weights.safetensors   the tensors (a flat name -> tensor table; safetensors parses a JSON header and
                          raw little-endian arrays, it can run no code); its header also holds a copy of
                          the metadata, so the two files are known to belong together
    meta.json             the metadata: the config that trained the weights, the dataset's content digest,
                          the metrics, the code version (gws.__version__ and the git commit when known),
                          the date; whatever else the saver adds

Both files are written atomically (a temporary file in the folder, then a rename): weights first, then
meta.json; a save killed between the two leaves weights whose own copy of the metadata the trainer puts
back (``repair=True``), while a plain load refuses the mismatched pair. Nothing here ever calls
``torch.load`` or ``pickle``: a ``.pt`` / ``.pth`` / ``.pkl`` file in the folder is never opened, and a
``weights.safetensors`` that is something else (a pickle, say) fails to parse as safetensors and is
refused. Every problem is one :class:`CheckpointError` line naming the file, what is
wrong, and what was expected.

The package ships trained weights in ``gws/models/weights/{features,stability,regrasp}`` (their data,
commands and metrics: ``weights/MODEL_CARD.md``); a checkpoint value ``default`` in the configuration names
them (:func:`resolve_checkpoint`). :func:`weights_digest` identifies a checkpoint's model weights (the
optimizer's state left out), so a model trained on features H can tell whether the encoder it is given is
the one it was trained on; :func:`export_checkpoint` copies a checkpoint without the optimizer's state.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

import gws
from gws.config.atomic import replacing

WEIGHTS = "weights.safetensors"
META = "meta.json"
FORMAT = "gws-checkpoint"
FORMAT_VERSION = 1
PICKLE_SUFFIXES = (".pt", ".pth", ".pkl", ".pickle", ".bin", ".ckpt")
"""Files that usually hold pickles: never opened, named in the error when the safetensors file is missing."""
_HEADER_KEY = "gws_meta"
SHIPPED = Path(__file__).resolve().parent / "weights"
"""The weights shipped in the package, one checkpoint folder per kind (:data:`SHIPPED_KINDS`)."""
SHIPPED_KINDS = ("features", "stability", "regrasp")
DEFAULT = "default"
"""The checkpoint value that names the shipped weights."""
OPTIMIZER_PREFIX = "optimizer."
"""Tensors of a training checkpoint that hold the optimizer's state, not the model's weights."""


class CheckpointError(ValueError):
    """A checkpoint is missing, damaged, unsafe, or does not fit what is expected (one line, the file named)."""


def code_version() -> dict[str, str]:
    """gws.__version__ and, when the package is a git checkout, its commit (with ``+dirty`` for local changes)."""
    out = {"gws_version": gws.__version__}
    root = Path(gws.__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                                timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
        out["git_commit"] = commit + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return out


def resolve_checkpoint(value: str | Path, kind: str) -> Path:
    """The folder a checkpoint value names: ``default`` is the shipped checkpoint of ``kind`` (one of
    :data:`SHIPPED_KINDS`), anything else a path (``~`` expanded)."""
    if kind not in SHIPPED_KINDS:
        raise ValueError(f"checkpoint kind {kind!r}: expected one of {', '.join(SHIPPED_KINDS)}")
    if str(value) == DEFAULT:
        return SHIPPED / kind
    return Path(value).expanduser()


def weights_digest(state: Mapping[str, torch.Tensor]) -> str:
    """A hash of a checkpoint's model tensors (names, dtypes, shapes and values; the optimizer's state,
    :data:`OPTIMIZER_PREFIX`, left out): equal for the same weights whatever else the file holds."""
    h = hashlib.sha256()
    for name in sorted(k for k in state if not k.startswith(OPTIMIZER_PREFIX)):
        t = state[name].detach().contiguous().cpu()
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        h.update(t.numpy().tobytes())
    return h.hexdigest()[:32]


def export_checkpoint(source: str | Path, target: str | Path) -> Path:
    """Copies the checkpoint in ``source`` to ``target`` without the optimizer's state (a shipped model needs
    only its weights; a third to a half of the size). The metadata is kept as it is (the code version and
    date of the training included) with ``exported`` added: from where, when, what was left out. Returns
    ``target``."""
    state, meta = load_checkpoint(source)
    kept = {k: v for k, v in state.items() if not k.startswith(OPTIMIZER_PREFIX)}
    meta = {**meta, "exported": {"from": str(source), "dropped": f"{len(state) - len(kept)} optimizer tensors",
                                 "utc": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")}}
    return save_checkpoint(target, kept, meta)


def save_checkpoint(directory: str | Path, state_dict: Mapping[str, torch.Tensor], meta: Mapping[str, Any]) -> Path:
    """Writes ``state_dict`` (name -> tensor) and ``meta`` (JSON-able) into ``directory``; adds ``format``,
    the code version and the date to the metadata. Returns the folder."""
    from safetensors.torch import save_file

    directory = Path(directory)
    full = {"format": FORMAT, "format_version": FORMAT_VERSION, **code_version(),
            "saved_utc": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"), **dict(meta)}
    text = json.dumps(full, indent=2, sort_keys=True)
    tensors = {k: v.detach().contiguous().cpu() for k, v in state_dict.items()}
    with replacing(directory / WEIGHTS) as tmp:
        save_file(tensors, str(tmp), metadata={_HEADER_KEY: text})
    with replacing(directory / META) as tmp:
        tmp.write_text(text + "\n")
    return directory


def _get(meta: Mapping[str, Any], dotted: str) -> Any:
    node: Any = meta
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise KeyError(dotted)
        node = node[part]
    return node


State = dict[str, torch.Tensor]


def load_checkpoint(directory: str | Path, expect: Mapping[str, Any] | None = None,
                    shapes: Mapping[str, Sequence[int]] | None = None, *,
                    repair: bool = False) -> tuple[State, dict[str, Any]]:
    """``(state_dict, meta)`` of the checkpoint in ``directory``.

    ``expect`` maps dotted metadata keys (``config.latent``, ``architecture.window``) to the values the
    caller needs; ``shapes`` maps tensor names to the shapes it needs (every name must be there). Any
    difference, a missing or unreadable file, or a weights file that is not safetensors raises
    :class:`CheckpointError`. ``repair``: a meta.json that is missing, unreadable or from another save is
    rewritten from the copy inside the weights (a save interrupted between the two files; the trainer
    resumes so)."""
    directory = Path(directory)
    weights, meta_path = directory / WEIGHTS, directory / META
    if not directory.is_dir():
        raise CheckpointError(f"{directory}: no such checkpoint folder (expected a folder holding {WEIGHTS} and "
                              f"{META}, as gws-train writes)")
    if not weights.is_file():
        pickles = sorted(p.name for p in directory.iterdir() if p.suffix in PICKLE_SUFFIXES)
        also = f"; {', '.join(pickles)} may hold a pickle and is never loaded (it could run code)" if pickles else ""
        raise CheckpointError(f"{weights}: missing: expected the weights as safetensors{also}")
    read = None
    if repair:
        read = _read_safetensors(weights)
        header = read[1]
        if header is not None and (not meta_path.is_file() or _text(meta_path) != header + "\n"):
            with replacing(meta_path) as tmp:
                tmp.write_text(header + "\n")
    if not meta_path.is_file():
        raise CheckpointError(f"{meta_path}: missing: expected the checkpoint's metadata (JSON) beside {WEIGHTS}")
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise CheckpointError(f"{meta_path}: unreadable: expected JSON metadata ({e})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise CheckpointError(f"{meta_path}: format is {got!r}: expected {FORMAT!r}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(f"{meta_path}: format_version is {meta.get('format_version')!r}: this gws reads "
                              f"version {FORMAT_VERSION}")
    state, header = read if read is not None else _read_safetensors(weights)
    if header is None or json.loads(header) != meta:
        raise CheckpointError(f"{meta_path}: does not belong to {WEIGHTS} (their metadata differ: a save was "
                              "interrupted between the two files, or one was copied from elsewhere): expected the "
                              "pair one save wrote")
    for key, want in (expect or {}).items():
        try:
            got = _get(meta, key)
        except KeyError:
            raise CheckpointError(f"{meta_path}: {key} is missing: expected {want!r}") from None
        if jsonable(got) != jsonable(want):
            raise CheckpointError(f"{meta_path}: {key} is {got!r}: expected {want!r}")
    for name, shape in (shapes or {}).items():
        if name not in state:
            raise CheckpointError(f"{weights}: tensor {name} is missing: expected shape {tuple(shape)}")
        if tuple(state[name].shape) != tuple(shape):
            raise CheckpointError(f"{weights}: tensor {name} has shape {tuple(state[name].shape)}: "
                                  f"expected {tuple(shape)}")
    return state, meta


def _text(path: Path) -> str | None:
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError):
        return None


def jsonable(value: Any) -> Any:
    """``value`` as JSON would give it back (tuples as lists), so that expectations compare with metadata."""
    return json.loads(json.dumps(value))


def _read_safetensors(path: Path) -> tuple[State, str | None]:
    """Tensors and the metadata copy of a safetensors file, parsed by safetensors alone (never unpickled)."""
    from safetensors import SafetensorError, safe_open

    try:
        with safe_open(str(path), framework="pt") as f:
            header = (f.metadata() or {}).get(_HEADER_KEY)
            state = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 (safe_open is not a mapping)
    except (SafetensorError, OSError, ValueError, RuntimeError) as e:
        first = _first_bytes(path)
        pickled = first[:1] == b"\x80" or first[:2] == b"PK"  # a pickle's protocol byte, torch.save's zip
        what = " (it starts like a pickle: refused, never unpickled)" if pickled else ""
        raise CheckpointError(f"{path}: not a safetensors file{what}: expected safetensors weights ({e})") from None
    return state, header


def _first_bytes(path: Path) -> bytes:
    try:
        with path.open("rb") as f:
            return f.read(2)
    except OSError:
        return b""
