"""OnnxPolicy on what ``aisra-train`` exports: parity with PyTorch (needs torch; the robot skips).

The policy's own checks run on the committed fixture in test_policy.py; this is the one test
that needs a network exported by :func:`training.export.export_artifact`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aisra.policy import OnnxPolicy

torch = pytest.importorskip("torch")

BEAMS = 360
CLASSES = ["forward", "left", "right"]


def scaler(beams: int = BEAMS) -> dict[str, object]:
    lo, hi = np.zeros(beams), np.full(beams, 3.5)
    scale = 1.0 / (hi - lo)
    return {
        "kind": "min_max",
        "feature_range": [0.0, 1.0],
        "n_samples_seen": 10,
        "data_min": lo.tolist(),
        "data_max": hi.tolist(),
        "scale": scale.tolist(),
        "min": (-lo * scale).tolist(),
    }


def test_exported_onnx_matches_torch_and_names_its_versions(tmp_path: Path) -> None:
    from training.export import export_artifact, torch_probabilities
    from training.nets import MLP

    torch.manual_seed(0)
    mlp = MLP(BEAMS, [16], len(CLASSES))
    export_artifact(mlp, tmp_path, classes=CLASSES, beams=BEAMS, scaler=scaler())
    policy = OnnxPolicy(tmp_path, intra_op_threads=1)
    x = np.random.default_rng(0).uniform(0.12, 3.5, size=(64, BEAMS)).astype(np.float32)
    probs = policy.predict_proba(x)
    assert probs.shape == (64, 3)
    np.testing.assert_allclose(probs, torch_probabilities(mlp, scaler(), x), atol=1e-6)
    meta = json.loads((tmp_path / "model.json").read_text())
    assert meta["classes"] == CLASSES and meta["invalid_value"] == "range_max"
    assert {"torch", "onnxruntime", "numpy"} <= set(meta["versions"])
