"""The evaluations from Python: ``gws.eval.grasping(...)`` and ``gws.eval.perception(...)`` run what
``gws-eval grasping`` and ``gws-eval perception`` run and return the same report (the dict their
``--report FILE.json`` holds).

Both call the evaluations' engines directly (:func:`gws.app.grasping_eval.plan_grasping` and
:func:`~gws.app.grasping_eval.run_grasping`; :func:`gws.app.perception_run.run_perception`), the same
functions the commands are a thin layer over; nothing is printed unless ``verbose``.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Mapping, Sequence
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
             out: str | Path | None = None, progress: Callable[[str, int, int], None] | None = None,
             verbose: bool = False, **options: Any) -> dict[str, Any]:
    """Runs the grasping tables (``gws-eval grasping``): the tree in simulation under each condition.

    Args:
        config: a YAML file laid over the defaults, or several in order (``--config``).
        overrides: single keys laid over the files (``--set``): ``["policy.max_trials=2"]`` or a mapping of
            dotted keys to values (``{"policy.max_trials": 2}``).
        report: also keep the report in this JSON file (``--report``).
        out: also write the Markdown report (``--out``).
        progress: told as each unit of episodes finishes: which (``section/condition: object``), the episodes
            done and the episodes in all.
        verbose: print the command's tables; otherwise nothing is printed.
        **options: the command's other options by their Python names (docs/commands.md), the fields of
            :class:`gws.app.grasping_eval.GraspingSettings`: ``objects="test"``, ``sections="touch"`` (or a
            list), ``conditions``, ``orientations``, ``touch_episodes=1``, ``vision_episodes``, ``features``,
            ``stability``, ``regrasp``, ``seed=0``, ``bootstrap``, ``jobs=1``, ``ray``, ``allow_overlap=True``.

    Returns:
        The report: per section and condition the success rates with 95 % intervals, the paired
        comparisons, the settings and every episode, as ``gws-eval grasping --report`` writes it.

    Raises:
        ValueError: an option the command does not take.
        EvalError: the evaluation refused its input (an object set, a condition, a checkpoint, an override),
            with the command's one-line message, or a worker failed.
        KeyboardInterrupt: interrupted.
    """
    from gws.app.config import ConfigError
    from gws.app.grasping_eval import GraspingSettings, plan_grasping, run_grasping
    from gws.app.grasping_report import print_tables, write_report
    from gws.app.runner import RunnerError, WorkerLost
    from gws.sim_backend.object_set import ObjectSetError

    fields = {f.name for f in dataclasses.fields(GraspingSettings)} - {"command"}
    unknown = sorted(set(options) - fields)
    if unknown:
        raise ValueError(f"gws.eval.grasping: no option {', '.join(unknown)}; expected some of "
                         f"{', '.join(sorted(fields))}")
    values = {k: _names(v) if k in ("sections", "conditions") else v for k, v in options.items()}
    command = _command("grasping", {"config": config, "set": overrides, **options})
    settings = GraspingSettings(**values, command=command)
    files = [] if config is None else [config] if isinstance(config, str | Path) else list(config)
    try:
        plan = plan_grasping([str(f) for f in files], settings, overrides)
    except (ConfigError, ObjectSetError, ValueError) as e:
        raise EvalError(f"gws-eval grasping: {e}", 2) from e
    try:
        result = run_grasping(plan, progress)
    except RunnerError as e:
        raise EvalError(f"gws-eval grasping: {e}", 1 if isinstance(e, WorkerLost) else 2) from e
    if verbose:
        from gws.app.console import make_console

        print_tables(make_console(), result)
    write_report(result, out, report)
    return result


def perception(data: str | Path, test_data: str | Path, features: str | Path, out: str | Path | None = None, *,
               features_with_lift: str | Path | None = None, report: str | Path | None = None,
               seed: int = 0, object_folds: int = 5, bootstrap: int = 1000, epochs: int | None = None,
               svm_solver: str = "liblinear", embedding: str = "tsne", threads: int = 1, figures: bool = True,
               progress: Callable[[str, int, int], None] | None = None, verbose: bool = False) -> dict[str, Any]:
    """Runs the perception tables (``gws-eval perception``): material and stability from haptic features.

    Args:
        data: the training dataset (``gws-collect --out DIR``).
        test_data: the test objects' dataset (``gws-collect --protocol test``).
        features: the auto-encoder checkpoint (``gws-train features``).
        out: also write the Markdown report (``--out``), its figures beside it; None: no report, no figures.
        features_with_lift: an auto-encoder trained on the with-lift window (without it ``features`` runs
            over that window too, as the report says).
        report: also keep the report in this JSON file (``--report``).
        seed: splits, classifiers and bootstrap.
        object_folds: folds of the objects-held-out column (>= 2).
        bootstrap: bootstrap resamples (>= 10).
        epochs: at most this many epochs of the deep network (None: its default).
        svm_solver: ``liblinear`` (LinearSVC) or ``sgd`` (the same hinge objective, faster).
        embedding: the plot of H, ``tsne`` or ``pca``.
        threads: torch CPU threads (>= 1).
        figures: draw the figures (with ``out``).
        progress: told as each step starts: what it does, the steps done and the steps in all.
        verbose: print the command's lines as it goes; otherwise nothing is printed.

    Returns:
        The report: the material and stability tables with 95 % intervals and paired comparisons, as
        ``gws-eval perception --report`` writes it.

    Raises:
        ValueError: ``svm_solver`` or ``embedding`` not one of its choices.
        EvalError: the evaluation refused its input (a dataset, a checkpoint, an option out of range), with
            the command's one-line message.
        KeyboardInterrupt: interrupted.
    """
    from gws.app.perception_data import EvalInputError
    from gws.app.perception_eval import Settings
    from gws.app.perception_report import write_report
    from gws.app.perception_run import run_perception
    from gws.data.records import RecordError
    from gws.models.checkpoint import CheckpointError

    for name, value, choices in (("svm_solver", svm_solver, ("liblinear", "sgd")),
                                 ("embedding", embedding, ("tsne", "pca"))):
        if value not in choices:
            raise ValueError(f"gws.eval.perception: {name}={value!r}: expected one of {', '.join(choices)}")
    settings = Settings(seed=seed, object_folds=object_folds, bootstrap=bootstrap, embedding=embedding,
                        figures=figures and out is not None, threads=threads)
    if epochs is not None:
        settings.deep["epochs"] = epochs
    settings.svm["solver"] = svm_solver
    log = print if verbose else None
    try:
        result = run_perception(data, test_data, features, features_with_lift, settings,
                                figures_dir=Path(out).parent if out is not None else None, progress=progress, log=log)
    except (EvalInputError, RecordError, CheckpointError) as e:
        raise EvalError(f"gws-eval: {e}", 2) from e
    write_report(result, out, report)
    return result


def _names(value: str | Sequence[str]) -> tuple[str, ...]:
    """A comma-separated string or a list of names, as a tuple."""
    items = value.split(",") if isinstance(value, str) else value
    return tuple(str(v).strip() for v in items if str(v).strip())


def _command(command: str, options: dict[str, Any]) -> str:
    """The ``gws-eval`` command line that would run ``options`` (the report names it): None and False left
    out, True a flag, ``config`` repeated per file, another list joined with commas."""
    argv = ["gws-eval", command]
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
    return " ".join(argv)
