"""How many inputs each parser property sees: its default in the normal run, ``GWS_FUZZ_EXAMPLES`` in a fuzzing
run (``GWS_FUZZ_EXAMPLES=20000 python -m pytest -m fuzz --hypothesis-show-statistics``, README "Reliability")."""

from __future__ import annotations

import os


def fuzz_examples(default: int) -> int:
    """``GWS_FUZZ_EXAMPLES`` when set (a fuzzing run), else ``default``."""
    value = os.environ.get("GWS_FUZZ_EXAMPLES", "")
    return int(value) if value.strip() else default
