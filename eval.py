"""The evaluations from Python: ``gws.eval.grasping(...)`` and ``gws.eval.perception(...)`` run what
``gws-eval grasping`` and ``gws-eval perception`` run and return the same report (the dict their
``--report FILE.json`` holds).

Thin on purpose: each builds the command line from its keyword arguments and calls the command
(:func:`gws.app.eval.main`), nothing printed unless ``verbose``; the evaluations themselves are the
commands' (:mod:`gws.app.eval`, :mod:`gws.app.eval_grasping`).
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


class EvalError(RuntimeError):
    """An evaluation refused its input or failed; ``str()`` is the command's one-line message.

    Attributes:
        exit_code: the command's exit status (2 for bad input, 1 when a worker was lost).
    """

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def grasping(config: str | Path | Sequence[str | Path] | None = None, *,
             overrides: Mapping[str, Any] | Sequence[str] | None = None, report: str | Path | None = None,
             verbose: bool = False, **options: Any) -> dict[str, Any]:
    """Runs the grasping tables (``gws-eval grasping``): the tree in simulation under each condition.

    Args:
        config: a YAML file laid over the defaults, or several in order (``--config``).
        overrides: single keys laid over the files (``--set``): ``["policy.max_trials=2"]`` or a mapping of
            dotted keys to values (``{"policy.max_trials": 2}``).
        report: also keep the report in this JSON file (``--report``).
        verbose: print what the command prints (its tables); otherwise nothing is printed.
        **options: the command's other options by their Python names (docs/commands.md), e.g.
            ``objects="test"``, ``sections="touch"`` (a list is joined with commas), ``touch_episodes=1``,
            ``jobs=1``, ``seed=0``, ``out="REPORT.md"``; True for a flag (``allow_overlap=True``).

    Returns:
        The report: per section and condition the success rates with 95 % intervals, the paired
        comparisons, the settings and every episode, as ``gws-eval grasping --report`` writes it.

    Raises:
        ValueError: an option the command does not take, or a value it cannot parse.
        EvalError: the command refused its input (an object set, a condition, a checkpoint) or failed.
        KeyboardInterrupt: interrupted.
    """
    return _run("grasping", {"config": config, "set": overrides, **options}, report, verbose)


def perception(data: str | Path, test_data: str | Path, features: str | Path, out: str | Path, *,
               report: str | Path | None = None, verbose: bool = False, **options: Any) -> dict[str, Any]:
    """Runs the perception tables (``gws-eval perception``): material and stability from haptic features.

    Args:
        data: the training dataset (``gws-collect --out DIR``).
        test_data: the test objects' dataset (``gws-collect --protocol test``).
        features: the auto-encoder checkpoint (``gws-train features``).
        out: the Markdown report; the figures go beside it.
        report: also keep the report in this JSON file (``--report``).
        verbose: print what the command prints; otherwise nothing is printed.
        **options: the command's other options by their Python names (docs/commands.md), e.g.
            ``features_with_lift=...``, ``seed=0``, ``epochs=5``, ``bootstrap=50``, ``no_figures=True``.

    Returns:
        The report: the material and stability tables with 95 % intervals and paired comparisons, as
        ``gws-eval perception --report`` writes it.

    Raises:
        ValueError: an option the command does not take, or a value it cannot parse.
        EvalError: the command refused its input (a dataset, a checkpoint, an option).
        KeyboardInterrupt: interrupted.
    """
    return _run("perception", {"data": data, "test_data": test_data, "features": features, "out": out, **options},
                report, verbose)


def _argv(command: str, options: dict[str, Any]) -> list[str]:
    """The command line of ``options``: None and False left out, True a flag, ``config`` repeated per file,
    another list joined with commas."""
    argv = [command]
    for key, value in options.items():
        flag = "--" + key.replace("_", "-")
        if value is None or value is False:
            continue
        if value is True:
            argv.append(flag)
        elif key == "config":
            files = [value] if isinstance(value, str | Path) else list(value)
            argv += [a for f in files for a in (flag, str(f))]
        elif key == "set":
            pairs = [f"{k}={json.dumps(v)}" for k, v in value.items()] if isinstance(value, Mapping) else list(value)
            argv += [a for pair in pairs for a in (flag, pair)]
        elif isinstance(value, list | tuple):
            argv += [flag, ",".join(str(v) for v in value)]
        else:
            argv += [flag, str(value)]
    return argv


def _run(command: str, options: dict[str, Any], report: str | Path | None, verbose: bool) -> dict[str, Any]:
    from gws.app.eval import main

    argv = _argv(command, options)
    with tempfile.TemporaryDirectory(prefix="gws-eval-") as tmp:
        path = Path(report) if report is not None else Path(tmp) / "report.json"
        err = io.StringIO()
        out = sys.stdout if verbose else io.StringIO()
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = main([*argv, "--report", str(path)])
        except SystemExit:  # argparse refused an option
            lines = err.getvalue().strip().splitlines()
            raise ValueError(lines[-1] if lines else f"gws-eval {command}: bad options") from None
        if code == 130:
            raise KeyboardInterrupt
        if code:
            lines = err.getvalue().strip().splitlines()
            raise EvalError(lines[-1] if lines else f"gws-eval {command}: exit status {code}", code)
        return json.loads(path.read_text())
