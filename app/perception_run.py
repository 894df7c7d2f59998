"""The perception evaluation from its inputs on disk: the training and test datasets and the auto-encoder
checkpoints loaded and checked against each other, then :func:`gws.app.perception_eval.evaluate_perception`
run on them. ``gws-eval perception`` (:mod:`gws.app.eval`) and ``gws.eval.perception`` both call
:func:`run_perception`; what they write, REPORT.md and the JSON, is :func:`gws.app.perception_report.write_report`'s.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from gws.app.perception_data import EvalInputError, load_part, windows_of
from gws.app.perception_eval import Progress, Settings, evaluate_perception

Log = Callable[[str], None]
"""Told one line per stage (what was loaded, a warning): the command prints them."""


def check_settings(settings: Settings) -> None:
    """Raises :class:`EvalInputError` naming the option out of its range."""
    if settings.object_folds < 2 or settings.bootstrap < 10 or settings.threads < 1:
        raise EvalInputError(f"--object-folds {settings.object_folds} (expected >= 2), --bootstrap "
                             f"{settings.bootstrap} (>= 10), --threads {settings.threads} (>= 1)")


def load_encoder(path: str | Path) -> Any:
    """The auto-encoder checkpoint folder ``path`` (:class:`gws.models.encoder.FeatureEncoder`)."""
    path = Path(path)
    if not path.is_dir():
        raise EvalInputError(f"{path}: no such checkpoint folder")
    from gws.models.encoder import FeatureEncoder

    return FeatureEncoder.load(path)


def run_perception(data: str | Path, test_data: str | Path, features: str | Path,
                   features_with_lift: str | Path | None = None, settings: Settings | None = None, *,
                   figures_dir: str | Path | None = None, progress: Progress | None = None,
                   log: Log | None = None) -> dict[str, Any]:
    """Both perception tables as the report dict (the JSON ``--report`` holds).

    Loads the datasets over the windows of the auto-encoder checkpoints (``features`` for the pre-lift
    window, ``features_with_lift`` for the with-lift one, or the first over both), checks that the
    checkpoints were trained at the datasets' rate, and evaluates. With ``figures_dir`` (and
    ``settings.figures``) the figures are drawn into it. ``torch`` runs on ``settings.threads`` threads.
    Raises :class:`EvalInputError`, :class:`~gws.data.records.RecordError` or
    :class:`~gws.models.checkpoint.CheckpointError`, each naming the file or option."""
    settings = settings or Settings()
    say = log or (lambda line: None)
    check_settings(settings)
    import torch

    torch.set_num_threads(settings.threads)
    enc_pre = load_encoder(features)
    enc_with = load_encoder(features_with_lift) if features_with_lift else None
    pre_w, with_w = windows_of(enc_pre, enc_with)
    say(f"gws-eval perception: features {features} ({pre_w.describe()})"
        + (f", with lift {features_with_lift} ({with_w.describe()})" if enc_with else
           f"; with lift ({with_w.describe()}) encoded by the same auto-encoder (no --features-with-lift)"))
    t0 = time.perf_counter()
    train_pre, test_pre = load_part(data, pre_w), load_part(test_data, pre_w)
    train_with, test_with = load_part(data, with_w), load_part(test_data, with_w)
    data_rate = train_pre.rate_hz * int(pre_w.downsample)
    for enc, path in ((enc_pre, features), (enc_with, features_with_lift)):
        if enc is not None and abs(float(enc.rate_hz) - data_rate) > 0.01 * data_rate:
            raise EvalInputError(f"{path}: trained on data sampled at {float(enc.rate_hz):g} Hz, {data} is "
                                 f"sampled at {data_rate:g} Hz")
    say(f"  loaded in {time.perf_counter() - t0:.0f} s: {train_pre.describe()}; {test_pre.describe()}")
    overlap = sorted(set(train_pre.objects) & set(test_pre.objects))
    if overlap:
        say(f"  warning: the test set holds training objects ({', '.join(overlap)})")
    from gws.app.perception_report import write_figures

    figures = functools.partial(write_figures, Path(figures_dir)) if figures_dir is not None else None
    report = evaluate_perception(train_pre, test_pre, train_with, test_with, enc_pre, enc_with, settings,
                                 progress=progress, figures=figures,
                                 encoder_names={"pre_lift": str(features),
                                                "with_lift": str(features_with_lift or features)})
    report["features"] = str(features)
    report["features_with_lift"] = str(features_with_lift) if features_with_lift else None
    return report
