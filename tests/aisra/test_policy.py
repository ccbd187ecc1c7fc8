"""The model artifact and OnnxPolicy: checks before driving, and the scan → class path."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from aisra.artifact import SCHEMA_VERSION, check_artifact, read_meta
from aisra.errors import ModelError
from aisra.policy import OnnxPolicy
from aisra.scan import ScanGeometry
from training.export import export_artifact, torch_probabilities
from training.nets import MLP

BEAMS = 360
CLASSES = ["forward", "left", "right"]


def scaler(beams: int = BEAMS) -> dict:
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


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    torch.manual_seed(0)
    mlp = MLP(BEAMS, [16], len(CLASSES))
    out = tmp_path_factory.mktemp("model")
    export_artifact(mlp, out, classes=CLASSES, beams=BEAMS, scaler=scaler())
    return out, mlp


def copy(model_dir, tmp_path):
    dst = tmp_path / "m"
    shutil.copytree(model_dir, dst)
    return dst


def edit_meta(model: Path, **fields: object) -> None:
    """Change fields of a copied model's model.json."""
    meta = json.loads((model / "model.json").read_text())
    meta.update(fields)
    (model / "model.json").write_text(json.dumps(meta))


def test_onnx_matches_torch_and_batches(model_dir):
    path, mlp = model_dir
    policy = OnnxPolicy(path, intra_op_threads=1)
    x = np.random.default_rng(0).uniform(0.12, 3.5, size=(64, BEAMS)).astype(np.float32)
    probs = policy.predict_proba(x)
    assert probs.shape == (64, 3)
    np.testing.assert_allclose(probs.sum(axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(probs, torch_probabilities(mlp, scaler(), x), atol=1e-6)
    assert policy.providers == ["CPUExecutionProvider"]


def test_predict_scan_runs_the_shared_preprocessing(model_dir):
    path, _ = model_dir
    policy = OnnxPolicy(path)
    g = ScanGeometry(-math.pi, 2 * math.pi / 720, 720, 0.1, 3.5)
    raw = np.full(720, 1.5, dtype=np.float32)
    raw[::7] = 0.0
    cls, probs, pre = policy.predict_scan(raw, g)
    assert pre.ranges.shape == (BEAMS,)
    assert 0 <= cls < 3 and cls == int(np.argmax(probs))
    np.testing.assert_allclose(probs, policy.predict_proba(pre.ranges[None])[0])


def test_model_json_fields(model_dir):
    path, _ = model_dir
    meta = json.loads((path / "model.json").read_text())
    assert meta["schema_version"] == SCHEMA_VERSION
    assert meta["classes"] == CLASSES and meta["beams"] == BEAMS
    assert meta["invalid_value"] == "range_max"
    assert set(meta["velocities"]) == set(CLASSES)
    assert {"torch", "onnxruntime", "numpy"} <= set(meta["versions"])


def test_sha_mismatch(model_dir, tmp_path):
    m = copy(model_dir[0], tmp_path)
    with (m / "model.onnx").open("ab") as f:
        f.write(b"\0")
    with pytest.raises(ModelError, match="SHA-256"):
        check_artifact(m)


def test_missing_files(model_dir, tmp_path):
    m = copy(model_dir[0], tmp_path)
    (m / "model.onnx").unlink()
    with pytest.raises(ModelError, match="no model.onnx"):
        OnnxPolicy(m)
    with pytest.raises(ModelError, match="no model.json"):
        OnnxPolicy(tmp_path)


def test_schema_version_and_garbled_json(model_dir, tmp_path):
    m = copy(model_dir[0], tmp_path)
    edit_meta(m, schema_version=99)
    with pytest.raises(ModelError, match="schema_version is 99"):
        read_meta(m)
    (m / "model.json").write_text("{")
    with pytest.raises(ModelError, match="not valid JSON"):
        read_meta(m)


def test_width_mismatch(model_dir, tmp_path):
    m = copy(model_dir[0], tmp_path)
    edit_meta(m, beams=180)
    with pytest.raises(ModelError, match="input width 360 does not match model.json's beams 180"):
        OnnxPolicy(m)


def test_corrupt_onnx_with_matching_checksum(model_dir, tmp_path):
    from aisra.artifact import sha256_file

    m = copy(model_dir[0], tmp_path)
    (m / "model.onnx").write_bytes(b"not an onnx graph")
    edit_meta(m, onnx_sha256=sha256_file(m / "model.onnx"))
    with pytest.raises(ModelError, match="onnxruntime cannot load it"):
        OnnxPolicy(m)


def test_unknown_provider(model_dir):
    with pytest.raises(ModelError, match="no provider NoSuchExecutionProvider"):
        OnnxPolicy(model_dir[0], providers=["NoSuchExecutionProvider"])
