"""Test models with memory: an ESN or a history MLP trained on :mod:`harness.memory_task`.

Fitting needs the training layer (numpy, scikit-learn, torch for the export); the artifact it
writes needs only onnxruntime. Small and fast: a 36-beam scan, a 120-unit reservoir.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from aisra.artifact import ModelMeta
from aisra.scan import RANGE_MAX
from harness.memory_task import PERIOD_NS, memory_episodes

BEAMS = 36
ESN_PARAMS: dict[str, Any] = {
    "units": 120,
    "leak": 0.3,
    "spectral_radius": 0.9,
    "washout": 0,
    "pool": 12,
    "ridge": 1e-2,
    "seed": 0,
}


def memory_rows(episodes: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(X, labels, phase)``: the episodes as ``[ranges…, recording, t]`` rows."""
    from training.temporal import with_meta

    x, y, stamps, phase = memory_episodes(episodes, BEAMS, seed=seed)
    return with_meta(x, np.zeros(len(x)), stamps * 1e-9), y, phase


def train_memory_model(
    out_dir: Path | str, kind: str = "esn", episodes: int = 60, **params: Any
) -> tuple[ModelMeta, Any]:
    """Fit ``kind`` on the memory task and export its step graph; ``(meta, pipeline)``."""
    from training.models import model_pipeline
    from training.temporal_export import export_step_artifact

    X, y, _ = memory_rows(episodes, seed=0)
    base = ESN_PARAMS if kind == "esn" else {"hidden": (32,), "epochs": 40, "window": 2}
    pipe = model_pipeline(kind, base | params).fit(X, y)
    est = pipe["mlp"]
    meta = export_step_artifact(
        kind,
        est,
        out_dir,
        classes=[str(c) for c in est.classes_],
        beams=BEAMS,
        scaler=pipe["scale"].scaler_,
        invalid_value=RANGE_MAX,
        training={"memory_task": True, "kind": kind},
    )
    return meta, pipe


__all__ = ["BEAMS", "ESN_PARAMS", "PERIOD_NS", "memory_rows", "train_memory_model"]
