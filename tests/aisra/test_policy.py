"""The model artifact and OnnxPolicy: checks before driving, and the scan → class path.

The model is the committed hand-weighted fixture (``tests/fixtures/sector_model``, written by
``harness/sector_model.py``): class ``k``'s logit is −4 per metre of the mean range over the 25
canonical beams within 12° of ``20° + 40°·k``. So the expected probabilities below are worked by
hand: a scene whose ranges are all equal gives every one of the 9 classes 1/9; a wall at 2.5 m
with one class's sector at 0.8 m gives that class ``1 / (1 + 8·e^(−4·1.7)) = 0.99117``; two such
sectors give each ``1 / (2 + 7·e^(−6.8)) = 0.49806``.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from aisra.artifact import SCHEMA_VERSION, check_artifact, read_meta, sha256_file
from aisra.errors import ModelError
from aisra.labels import CLASS_NAMES
from aisra.policy import OnnxPolicy
from aisra.scan import ScanGeometry

ONE_SECTOR = 0.99117  # 1 / (1 + 8·e^−6.8)
TWO_SECTORS = 0.49806  # 1 / (2 + 7·e^−6.8)


def scene(near: dict[str, float], wall: float = 2.5) -> npt.NDArray[np.float32]:
    """360 canonical beams at ``wall``; each named class's 25 sector beams at its range."""
    r = np.full(360, wall, dtype=np.float32)
    for name, dist in near.items():
        centre = 20 + 40 * CLASS_NAMES.index(name)  # degrees = beam index on this grid
        r[centre - 12 : centre + 13] = dist
    return r


def copy(model_dir: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "m"
    shutil.copytree(model_dir, dst)
    return dst


def edit_meta(model: Path, **fields: object) -> None:
    """Change fields of a copied model's model.json."""
    meta = json.loads((model / "model.json").read_text())
    meta.update(fields)
    (model / "model.json").write_text(json.dumps(meta))


def test_fixture_is_regenerated_byte_for_byte(sector_model: Path, tmp_path: Path) -> None:
    """The committed artifact is exactly what the generator writes: it cannot drift."""
    pytest.importorskip("onnx")
    from harness.sector_model import write_sector_model

    write_sector_model(tmp_path)
    for name in ("model.onnx", "model.json"):
        assert (tmp_path / name).read_bytes() == (sector_model / name).read_bytes(), name


def test_fixture_is_a_complete_artifact(sector_model: Path) -> None:
    meta, onnx_path = check_artifact(sector_model)  # SHA-256 of model.onnx matches
    assert meta.onnx_sha256 == sha256_file(onnx_path)
    raw = json.loads((sector_model / "model.json").read_text())
    assert raw["schema_version"] == SCHEMA_VERSION
    assert raw["classes"] == list(CLASS_NAMES) and raw["beams"] == 360
    assert raw["invalid_value"] == "range_max"
    assert raw["velocities"]["forward"] == [0.15, 0.0]
    assert raw["velocities"]["backward_right"] == [-0.08, -0.8]
    assert raw["velocities"]["stop"] == [0.0, 0.0]
    assert set(raw["velocities"]) == set(CLASS_NAMES)
    scaler = raw["scaler"]
    assert scaler["kind"] == "min_max" and len(scaler["scale"]) == len(scaler["min"]) == 360
    assert raw["created"] is None and raw["versions"] == {}  # nothing that changes per run


def test_hand_worked_probabilities(policy: OnnxPolicy) -> None:
    assert policy.classes == list(CLASS_NAMES)
    uniform = policy.predict_proba(np.full((1, 360), 2.0, dtype=np.float32))[0]
    np.testing.assert_allclose(uniform, 1 / 9, atol=1e-6)
    for name in CLASS_NAMES:
        p = policy.predict_proba(scene({name: 0.8})[None])[0]
        assert int(p.argmax()) == CLASS_NAMES.index(name)
        assert p.max() == pytest.approx(ONE_SECTOR, abs=1e-5), name
        rest = np.delete(p, CLASS_NAMES.index(name))
        np.testing.assert_allclose(rest, (1 - ONE_SECTOR) / 8, atol=1e-6)
    p = policy.predict_proba(scene({"forward": 0.8, "left": 0.8})[None])[0]
    assert p[[0, 2]].tolist() == pytest.approx([TWO_SECTORS, TWO_SECTORS], abs=1e-5)
    # Only differences between sectors count: the same scene 1 m further away all round.
    far = policy.predict_proba(scene({"right": 1.8}, wall=3.5)[None])[0]
    near = policy.predict_proba(scene({"right": 0.8}, wall=2.5)[None])[0]
    np.testing.assert_allclose(far, near, atol=1e-6)


def test_batches_give_what_single_scans_give(policy: OnnxPolicy) -> None:
    x = np.random.default_rng(0).uniform(0.12, 3.5, size=(64, 360)).astype(np.float32)
    probs = policy.predict_proba(x)
    assert probs.shape == (64, 9) and probs.dtype == np.float32
    np.testing.assert_allclose(probs.sum(axis=1), 1.0, atol=1e-5)
    one_by_one = np.stack([policy.predict_proba(row)[0] for row in x])
    np.testing.assert_allclose(probs, one_by_one, atol=1e-7)
    assert policy.providers == ["CPUExecutionProvider"]
    single = OnnxPolicy(policy.model_dir, intra_op_threads=1)
    np.testing.assert_allclose(single.predict_proba(x), probs, atol=1e-7)


def test_predict_scan_runs_the_shared_preprocessing(policy: OnnxPolicy) -> None:
    # 720 beams from −179.75°: sensor beam j at (j/2 − 179.75)°, so canonical beam i's bin
    # [i − 0.5°, i + 0.5°) holds exactly the two sensor beams at i ∓ 0.25°. An obstacle at 0.5 m
    # within 12° of 100° (the "left" bearing), 1.5 m elsewhere, every 7th return dropped as 0.0.
    g = ScanGeometry(-math.pi + math.pi / 720, 2 * math.pi / 720, 720, 0.1, 3.5)
    deg = np.arange(720) / 2 - 179.75
    raw = np.where(np.abs(deg - 100) <= 12, 0.5, 1.5).astype(np.float32)
    raw[::7] = 0.0
    cls, probs, pre = policy.predict_scan(raw, g)
    assert pre.ranges.shape == (360,)
    assert int(pre.invalid) == 103  # ceil(720 / 7)
    # Each canonical bin holds two sensor beams, never both dropped: no invalid value left.
    assert pre.ranges.max() == 1.5 and pre.ranges.min() == 0.5
    assert policy.classes[cls] == "left" and cls == int(np.argmax(probs))
    np.testing.assert_allclose(probs, policy.predict_proba(pre.ranges[None])[0])


def test_sha_mismatch(sector_model: Path, tmp_path: Path) -> None:
    m = copy(sector_model, tmp_path)
    with (m / "model.onnx").open("ab") as f:
        f.write(b"\0")
    with pytest.raises(ModelError, match="SHA-256"):
        check_artifact(m)


def test_missing_files(sector_model: Path, tmp_path: Path) -> None:
    m = copy(sector_model, tmp_path)
    (m / "model.onnx").unlink()
    with pytest.raises(ModelError, match="no model.onnx"):
        OnnxPolicy(m)
    with pytest.raises(ModelError, match="no model.json"):
        OnnxPolicy(tmp_path)


def test_schema_version_and_garbled_json(sector_model: Path, tmp_path: Path) -> None:
    m = copy(sector_model, tmp_path)
    edit_meta(m, schema_version=99)
    with pytest.raises(ModelError, match="schema_version is 99"):
        read_meta(m)
    (m / "model.json").write_text("{")
    with pytest.raises(ModelError, match="not valid JSON"):
        read_meta(m)


def test_width_mismatch(sector_model: Path, tmp_path: Path) -> None:
    m = copy(sector_model, tmp_path)
    edit_meta(m, beams=180)
    with pytest.raises(ModelError, match="input width 360 does not match model.json's beams 180"):
        OnnxPolicy(m)


def test_class_count_mismatch(sector_model: Path, tmp_path: Path) -> None:
    m = copy(sector_model, tmp_path)
    edit_meta(m, classes=["forward", "left", "right"])
    with pytest.raises(ModelError, match="9 outputs but model.json names 3 classes"):
        OnnxPolicy(m)


def test_corrupt_onnx_with_matching_checksum(sector_model: Path, tmp_path: Path) -> None:
    m = copy(sector_model, tmp_path)
    (m / "model.onnx").write_bytes(b"not an onnx graph")
    edit_meta(m, onnx_sha256=sha256_file(m / "model.onnx"))
    with pytest.raises(ModelError, match="onnxruntime cannot load it"):
        OnnxPolicy(m)


def test_unknown_provider(sector_model: Path) -> None:
    with pytest.raises(ModelError, match="no provider NoSuchExecutionProvider"):
        OnnxPolicy(sector_model, providers=["NoSuchExecutionProvider"])
