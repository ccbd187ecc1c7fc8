"""aisra.adaptive_policy: the ESN and MLP splits (onnxruntime features, numpy readout), learning a
correction, revert, and save → load (the saved model gives the adapted probabilities in
onnxruntime); an MLP exported before adaptation loads but cannot adapt, and says why."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aisra.adaptive_policy import AdaptivePolicy, adaptable, class_of_command, not_adaptable
from aisra.artifact import check_artifact, sha256_file
from aisra.errors import ModelError
from aisra.policy import OnnxPolicy

pytest.importorskip("torch")

from harness.memory_model import memory_rows, train_memory_model
from harness.random_mlp import export_random_mlp, random_scans
from harness.sector_model import write_sector_model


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
    assert ad.target > 0 and ad.rls.W.shape == (121, len(ad.classes))
    ad.reset_state()
    for r, p in zip(rows, ref, strict=True):
        out = ad.step_proba(r)
        np.testing.assert_array_equal(out, p)  # not adapted: the graph's own probabilities
        assert ad.features is not None
        np.testing.assert_allclose(ad.readout_proba(ad.features), p, atol=1e-5)


def test_the_adapted_session_is_built_by_the_first_learn(esn_dir: Path) -> None:
    ad = AdaptivePolicy(esn_dir)
    assert ad._adapted_session is None  # not at load: no second copy of the model
    ad.reset_state()
    ad.step_proba(scans()[0])
    assert ad.learn(0).accepted and ad._adapted_session is not None
    session = ad._adapted_session
    ad.revert()
    ad.learn(1)
    assert ad._adapted_session is session  # kept across revert, built once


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


def test_an_mlp_exported_before_adaptation_loads_but_cannot_adapt(sector_model: Path) -> None:
    plain = OnnxPolicy(sector_model)  # the committed fixture: no features output
    assert plain.meta.kind == "mlp" and not adaptable(plain.meta)
    reason = not_adaptable(plain.meta)
    assert reason is not None and "exported before on-line adaptation" in reason
    with pytest.raises(ModelError, match="exported before on-line adaptation"):
        AdaptivePolicy(sector_model)


@pytest.fixture(scope="module")
def mlp_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 2-hidden-layer MLP with random weights and biases, exported as aisra-train does."""
    return export_random_mlp(tmp_path_factory.mktemp("mlp") / "model", (24, 16), seed=0)


@pytest.mark.parametrize("kind", ["trained", "hand_weighted"])
def test_the_mlp_readout_reproduces_the_graph_learns_and_saves(
    kind: str, mlp_dir: Path, tmp_path: Path
) -> None:
    if kind == "trained":
        model = mlp_dir
    else:  # torch-free: the hand-weighted fixture's adaptable variant
        pytest.importorskip("onnx")
        model = tmp_path / "sector"
        write_sector_model(model, features=True)
    ad = AdaptivePolicy(model, forgetting=1.0, alpha=1.0)
    info = ad.meta.training["readout"]
    assert adaptable(ad.meta) and info["features"] == "features"
    assert info["layout"] == ("out_in" if kind == "trained" else "in_out") and ad.target > 0
    rows = random_scans(40, seed=7)
    ref = OnnxPolicy(model).predict_proba(rows)
    units = ad.rls.W.shape[0] - 1
    assert units == (16 if kind == "trained" else 360)
    for r, p in zip(rows, ref, strict=True):
        out = ad.step_proba(r)
        np.testing.assert_array_equal(out, p)  # not adapted: the graph's own probabilities
        assert ad.features is not None and ad.features.shape == (units + 1,)
        np.testing.assert_allclose(ad.readout_proba(ad.features), p, atol=1e-5)

    # Corrections: the first 10 scans, each taught as the class it is least sure of.
    taught = ref[:10].argmin(axis=1)
    for r, c in zip(rows[:10], taught, strict=True):
        ad.step_proba(r)
        assert ad.learn(int(c)).accepted
    after = ad.predict_proba(rows)
    assert ad.adapted and (after[:10].argmax(axis=1) == taught).mean() >= 0.9
    for r, p in zip(rows, after, strict=True):  # the graph fed the readout = RLS's readout
        np.testing.assert_allclose(ad.step_proba(r), p, atol=1e-5)
        assert ad.features is not None
        np.testing.assert_allclose(ad.readout_proba(ad.features), p, atol=1e-5)
    assert not np.allclose(after, ref, atol=1e-3)
    saved = tmp_path / "adapted"
    ad.save(saved)
    check_artifact(saved)
    np.testing.assert_allclose(OnnxPolicy(saved).predict_proba(rows), after, atol=1e-5)
    again = AdaptivePolicy(saved)
    np.testing.assert_allclose(again.rls.W0, ad.rls.W, atol=1e-6)
    ad.revert()
    np.testing.assert_array_equal(ad.predict_proba(rows), ref)


def test_a_readout_that_does_not_fit_the_features_is_refused(tmp_path: Path) -> None:
    pytest.importorskip("onnx")
    model = tmp_path / "sector"
    write_sector_model(model, features=True)
    meta = json.loads((model / "model.json").read_text())
    meta["training"]["readout"]["layout"] = "out_in"  # [360, 9] read as [classes, features]
    (model / "model.json").write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="does not fit 360 features and 9 classes"):
        AdaptivePolicy(model)
    meta["training"]["readout"] |= {"layout": "in_out", "features": "hidden"}
    (model / "model.json").write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="no features output 'hidden'"):
        AdaptivePolicy(model)


def test_class_of_command_is_the_nearest_in_the_clamped_units() -> None:
    table = np.array([[0.2, 0.0], [0.1, 1.0], [0.1, -1.0], [0.0, 0.0]])
    assert class_of_command(0.19, 0.05, table, (0.22, 2.84)) == 0
    assert class_of_command(0.05, 0.9, table, (0.22, 2.84)) == 1
    assert class_of_command(0.0, -2.0, table, (0.22, 2.84)) == 2
    assert class_of_command(0.0, 0.0, table, (0.22, 2.84)) == 3
