"""The node's test model: aisra-train's pipeline fitted on synthetic class scenes.

The scenes are :func:`harness.synthetic.labeled_scans` with distractors and 180° views, so the
model copes with the stop-zone and field-of-view tests. Fitting needs torch and scikit-learn
(the training layer); the model it writes needs only onnxruntime.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from aisra.artifact import ModelMeta, check_artifact
from aisra.errors import ModelError
from aisra.labels import CLASS_NAMES
from harness.synthetic import labeled_scans


def train_synthetic_model(
    out_dir: Path | str,
    *,
    classes: Sequence[str] = CLASS_NAMES,
    beams: int = 360,
    hidden: Sequence[int] = (64,),
    epochs: int = 70,
    seed: int = 0,
) -> ModelMeta:
    """Fit aisra-train's pipeline (min-max scaler + MLP) and export it to ``out_dir``."""
    from data_tools.scaler import scaler_to_dict
    from training.export import export_artifact
    from training.train import make_pipeline

    x, labels = labeled_scans(
        60 * len(classes), beams, classes, seed, distractors=0.3, half_view=0.3
    )
    index = {c: i for i, c in enumerate(classes)}
    y = np.array([index[c] for c in labels.tolist()], dtype=np.int64)
    pipe = make_pipeline(
        hidden=tuple(hidden), epochs=epochs, batch_size=128, learning_rate=3e-3, seed=seed
    ).fit(x, y)  # y indexes ``classes``, so the model's outputs come in that order
    return export_artifact(
        pipe["mlp"].model_,
        out_dir,
        classes=list(classes),
        beams=beams,
        scaler=scaler_to_dict(pipe["scale"]),
        training={"synthetic": True, "epochs": epochs, "seed": seed},
        train_rows=x.astype(np.float32),
    )


def cached_synthetic_model(cache_dir: Path | str, **options: object) -> Path:
    """:func:`train_synthetic_model` once per version of the code that makes it.

    The model lands in ``cache_dir/<key>``, keyed by the sources of this module, the network and
    the exporter, torch's version and ``options``; a later call with the same key reuses it
    (after :func:`aisra.artifact.check_artifact`), so several test modules train it once.
    """
    import torch

    import training.estimator
    import training.export
    import training.loop
    import training.nets
    from aisra import artifact
    from harness import synthetic

    h = hashlib.sha256(repr(sorted(options.items())).encode())
    h.update(torch.__version__.encode())
    sources = (
        synthetic,
        training.estimator,
        training.export,
        training.loop,
        training.nets,
        artifact,
    )
    for module in (__file__, *(m.__file__ for m in sources)):
        h.update(Path(str(module)).read_bytes())
    out = Path(cache_dir) / f"synthetic-{h.hexdigest()[:16]}"
    try:
        check_artifact(out)
    except ModelError:
        train_synthetic_model(out, **options)  # type: ignore[arg-type]
    return out


__all__ = ["cached_synthetic_model", "train_synthetic_model"]
