"""A small model trained on synthetic scans, for the node's tests and the benchmarks.

The world is simple on purpose: every scan sees a wall at a random distance all round, and one
obstacle whose bearing says the class (class ``k`` of :data:`aisra.labels.CLASS_NAMES` has its
obstacle centred at ``20° + 40°·k``). Some scans also carry a small near spot at a random bearing
(which the model learns to ignore) or see only their front half (a 180° sensor), so the model
copes with the stop-zone and field-of-view tests. Training needs torch and scikit-learn.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from aisra.artifact import ModelMeta, check_artifact
from aisra.errors import ModelError
from aisra.labels import CLASS_NAMES
from aisra.scan import TWO_PI, ScanGeometry

RANGE_MIN = 0.12
RANGE_MAX = 3.5
OBSTACLE_RANGE = 0.8  # m
OBSTACLE_HALF_WIDTH = math.radians(12.0)


def canonical_geometry(beams: int = 360) -> ScanGeometry:
    """A full-circle scan starting straight ahead, as the LDS-01 gives it."""
    return ScanGeometry(0.0, TWO_PI / beams, beams, RANGE_MIN, RANGE_MAX)


def class_bearing(class_name: str) -> float:
    """Bearing (rad, CCW from ahead) of the obstacle that marks ``class_name``."""
    return math.radians(20.0 + 40.0 * CLASS_NAMES.index(class_name))


def synthetic_ranges(
    class_name: str,
    geometry: ScanGeometry,
    rng: np.random.Generator | None = None,
    *,
    wall: float = 2.5,
    noise: float = 0.02,
) -> npt.NDArray[np.float32]:
    """One raw scan of ``class_name``'s world in ``geometry`` (float32 metres)."""
    rng = rng or np.random.default_rng(0)
    angles = geometry.angle_min + np.arange(geometry.count) * geometry.angle_increment
    off = np.abs(np.mod(angles - class_bearing(class_name) + math.pi, TWO_PI) - math.pi)
    r = wall + noise * rng.standard_normal(geometry.count)
    r[off <= OBSTACLE_HALF_WIDTH] = OBSTACLE_RANGE
    return np.clip(r, RANGE_MIN, RANGE_MAX).astype(np.float32)


def training_set(
    n_per_class: int, classes: Sequence[str], beams: int = 360, seed: int = 0
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.int64]]:
    """Preprocessed-looking ``(n, beams)`` scans and their class indices (into ``classes``)."""
    rng = np.random.default_rng(seed)
    geometry = canonical_geometry(beams)
    angles = geometry.angle_min + np.arange(beams) * geometry.angle_increment
    rear = np.abs(np.mod(angles + math.pi, TWO_PI) - math.pi) > math.pi / 2
    xs, ys = [], []
    for k, name in enumerate(classes):
        for _ in range(n_per_class):
            r = synthetic_ranges(name, geometry, rng, wall=float(rng.uniform(1.5, RANGE_MAX)))
            if rng.random() < 0.3:  # a small near spot anywhere, to be ignored
                j = int(rng.integers(beams))
                r[np.arange(j - 1, j + 2) % beams] = rng.uniform(0.13, 0.3)
            if rng.random() < 0.3 and math.cos(class_bearing(name)) > 0.2:  # a 180° sensor
                r[rear] = RANGE_MAX
            xs.append(r)
            ys.append(k)
    return np.stack(xs), np.asarray(ys, dtype=np.int64)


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
    from aisra.scaler import scaler_to_dict
    from training.export import export_artifact
    from training.train import make_pipeline

    x, y = training_set(60, classes, beams, seed)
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

    h = hashlib.sha256(repr(sorted(options.items())).encode())
    h.update(torch.__version__.encode())
    sources = (training.estimator, training.export, training.loop, training.nets, artifact)
    for module in (__file__, *(m.__file__ for m in sources)):
        h.update(Path(str(module)).read_bytes())
    out = Path(cache_dir) / f"synthetic-{h.hexdigest()[:16]}"
    try:
        check_artifact(out)
    except ModelError:
        train_synthetic_model(out, **options)  # type: ignore[arg-type]
    return out


__all__ = [
    "cached_synthetic_model",
    "canonical_geometry",
    "class_bearing",
    "synthetic_ranges",
    "train_synthetic_model",
    "training_set",
]
