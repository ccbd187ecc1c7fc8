"""aisra.readout: the ESN split (onnxruntime features, numpy readout), learning a correction,
revert, and save → load (the saved model gives the adapted probabilities in onnxruntime)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aisra.artifact import check_artifact, sha256_file
from aisra.errors import ModelError
from aisra.policy import OnnxPolicy
from aisra.readout import AdaptivePolicy, adaptable, class_of_command

pytest.importorskip("torch")

from harness.memory_model import memory_rows, train_memory_model


@pytest.fixture(scope="module")
def esn_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("esn") / "model"
    train_memory_model(out, "esn")
    return out


def scans() -> np.ndarray:
    X, _, _ = memory_rows(4, seed=3)
    return X[:, :-2].astype(np.float32)


def run(policy: OnnxPolicy, rows: np.ndarray) -> np.ndarray:
    policy.reset_state()
    return np.stack([policy.step_proba(r) for r in rows])


def test_the_numpy_readout_reproduces_the_graph(esn_dir: Path) -> None:
    rows = scans()[:80]
    ref = run(OnnxPolicy(esn_dir), rows)
    ad = AdaptivePolicy(esn_dir)
    assert adaptable(ad.meta) and ad.meta.training["readout"]["weights"] == "W_out"
    assert ad.temperature > 0 and ad.rls.W.shape == (121, len(ad.classes))
    ad.reset_state()
    for r, p in zip(rows, ref, strict=True):
        out = ad.step_proba(r)
        np.testing.assert_array_equal(out, p)  # not adapted: the graph's own probabilities
        assert ad.features is not None
        np.testing.assert_allclose(ad.readout_proba(ad.features), p, atol=2e-5)


def test_corrections_change_the_class_then_save_load_and_revert(
    esn_dir: Path, tmp_path: Path
) -> None:
    rows = scans()[:60]
    ad = AdaptivePolicy(esn_dir, forgetting=0.999, alpha=1.0)
    before = run(ad, rows)
    wrong = int(before[-1].argmax())
    target = (wrong + 1) % len(ad.classes)
    # The person corrects the last 20 scans of the sequence to `target`.
    ad.reset_state()
    for i, r in enumerate(rows):
        ad.step_proba(r)
        if i >= len(rows) - 20:
            assert ad.learn(target).accepted
    assert ad.adapted and ad.corrections[ad.classes[target]] == 20
    assert ad.rls.drift > 0
    after = run(ad, rows)
    assert int(after[-1].argmax()) == target
    assert (after[-20:].argmax(axis=1) == target).mean() >= 0.9

    saved = tmp_path / "adapted"
    meta = ad.save(saved)
    check_artifact(saved)
    prov = json.loads((saved / "model.json").read_text())["training"]["adapted"]
    assert prov["parent_sha256"] == sha256_file(esn_dir / "model.onnx") == ad.meta.onnx_sha256
    assert prov["corrections"][ad.classes[target]] == 20 and prov["forgetting"] == 0.999
    assert prov["alpha"] == 1.0 and prov["time"] and meta.onnx_sha256 != ad.meta.onnx_sha256
    loaded = run(OnnxPolicy(saved), rows)  # plain onnxruntime, unchanged loader
    np.testing.assert_allclose(loaded, after, atol=2e-5)
    # The saved model adapts further from its own readout.
    again = AdaptivePolicy(saved)
    np.testing.assert_allclose(again.rls.W0, ad.rls.W, atol=1e-6)

    ad.revert()
    assert not ad.adapted and ad.rls.drift == 0.0
    np.testing.assert_array_equal(run(ad, rows), before)


def test_a_model_without_an_adaptable_readout_is_refused(sector_model: Path) -> None:
    with pytest.raises(ModelError, match="no adaptable readout"):
        AdaptivePolicy(sector_model)


def test_class_of_command_is_the_nearest_in_the_clamped_units() -> None:
    table = np.array([[0.2, 0.0], [0.1, 1.0], [0.1, -1.0], [0.0, 0.0]])
    assert class_of_command(0.19, 0.05, table, (0.22, 2.84)) == 0
    assert class_of_command(0.05, 0.9, table, (0.22, 2.84)) == 1
    assert class_of_command(0.0, -2.0, table, (0.22, 2.84)) == 2
    assert class_of_command(0.0, 0.0, table, (0.22, 2.84)) == 3
