"""Policies with memory in onnxruntime: step parity over long sequences, model.json's kind and
state, and the controller's reset rules (node start, watchdog, re-enable, stamp jumps; an unusable
scan does not advance the state)."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("torch")

from aisra.control import UNUSABLE_SCAN, Controller
from aisra.errors import ModelError
from aisra.policy import OnnxPolicy
from harness.memory_model import BEAMS, memory_rows, train_memory_model
from harness.memory_task import cue_scan
from harness.synthetic import canonical_geometry
from training.temporal_export import STEP_TOLERANCE, onnx_sequence

G = canonical_geometry(BEAMS)


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, Any]]:
    root = tmp_path_factory.mktemp("stateful")
    out = {}
    for kind in ("esn", "history"):
        _, pipe = train_memory_model(root / kind, kind, **({"epochs": 10} if kind != "esn" else {}))
        out[kind] = (root / kind, pipe)
    return out


@pytest.mark.parametrize("kind", ["esn", "history"])
def test_step_parity_over_thousands_of_steps(kind: str, models: dict) -> None:
    model_dir, pipe = models[kind]
    X, _, _ = memory_rows(250, seed=5)  # 3000 steps in one sequence, the state never reset
    assert len(X) == 3000
    onnx_p = onnx_sequence(OnnxPolicy(model_dir), X, reset_gap=1.0)
    ref = pipe.predict_proba(X)
    diff = np.abs(onnx_p - ref).max(axis=1)
    assert (onnx_p.argmax(1) == ref.argmax(1)).all()
    assert diff.max() <= STEP_TOLERANCE[kind]
    # the error does not grow along the sequence
    assert diff[-500:].max() <= 2 * diff[:500].max() + 1e-6


def test_model_json_describes_kind_state_and_reset(models: dict) -> None:
    meta = json.loads((models["esn"][0] / "model.json").read_text())
    assert meta["kind"] == "esn"
    state = meta["state"]
    assert (state["input"], state["output"], state["init"]) == ("state", "state_out", "zeros")
    assert meta["state"]["shape"] == [1, 120]
    policy = OnnxPolicy(models["history"][0])
    assert policy.meta.kind == "history" and policy.state is not None
    assert policy.state.shape == (1, 2, BEAMS) and policy.state.init == "repeat_scan"


def test_unknown_kind_is_refused(models: dict, tmp_path: Path) -> None:
    m = tmp_path / "m"
    shutil.copytree(models["esn"][0], m)
    meta = json.loads((m / "model.json").read_text())
    meta["kind"] = "transformer"
    (m / "model.json").write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="model kind 'transformer' is not one this AISRA knows"):
        OnnxPolicy(m)
    meta["kind"] = "esn"
    del meta["state"]
    (m / "model.json").write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="needs a state"):
        OnnxPolicy(m)


def scans(side: int, n: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [cue_scan(BEAMS, side, rng, 0.0) for _ in range(n)]


HOLD = cue_scan(BEAMS, 0, np.random.default_rng(9), 0.0)


def drive(c: Controller, rows: list[np.ndarray], t0: float = 0.0) -> list[str]:
    return [c.step(r, G, t0 + 0.1 * i).class_name for i, r in enumerate(rows)]


@pytest.fixture
def esn_controller(models: dict) -> Controller:
    return Controller(OnnxPolicy(models["esn"][0]))


def test_memory_decides_the_hold_scans(esn_controller: Controller) -> None:
    c = esn_controller
    for side, turn in ((1, "right"), (-1, "left")):
        c.reset()
        names = drive(c, [*scans(0, 3), *scans(side, 3), HOLD, HOLD, HOLD])
        assert names[6:] == [turn] * 3  # the same scan, the class only memory gives


def fresh_hold(models: dict) -> str:
    return Controller(OnnxPolicy(models["esn"][0])).step(HOLD, G, 0.0).class_name


def test_node_start_watchdog_and_re_enable_reset_the_state(models: dict) -> None:
    policy = OnnxPolicy(models["esn"][0])
    c = Controller(policy)
    fresh = c.step(HOLD, G, 0.0).probabilities.copy()  # node start: the state is fresh
    drive(c, scans(1, 3), 0.1)
    remembered = c.step(HOLD, G, 0.4).probabilities
    assert not np.allclose(remembered, fresh, atol=1e-3)
    for reset in (c.stop, c.reset):  # the node's watchdog calls stop(), re-enable reset()
        drive(c, scans(1, 3), 1.0)
        reset()
        np.testing.assert_allclose(c.step(HOLD, G, 1.5).probabilities, fresh, atol=1e-6)


def test_a_stamp_jump_resets_the_state_a_dropped_scan_does_not(models: dict) -> None:
    c = Controller(OnnxPolicy(models["esn"][0]))
    fresh = c.step(HOLD, G, 100.0).probabilities.copy()
    drive(c, scans(1, 3), 0.0)  # stamps jump back 100 s: a reset, then the cue
    resets = c.state_resets
    after_drop = c.step(HOLD, G, 0.2 + 0.3).probabilities  # one dropped scan (0.3 s): carried
    assert c.state_resets == resets
    assert not np.allclose(after_drop, fresh, atol=1e-3)
    drive(c, scans(1, 3), 1.0)
    jumped = c.step(HOLD, G, 1.2 + 5.0).probabilities  # 5 s later: the memory is gone
    assert c.state_resets == resets + 1
    np.testing.assert_allclose(jumped, fresh, atol=1e-6)


def test_an_unusable_scan_does_not_advance_the_state(models: dict) -> None:
    a = Controller(OnnxPolicy(models["esn"][0]))
    b = Controller(OnnxPolicy(models["esn"][0]))
    cue = scans(-1, 3)
    drive(a, cue)
    drive(b, cue)
    bad = np.full(BEAMS, math.nan, dtype=np.float32)
    assert b.step(bad, G, 0.3).reason == UNUSABLE_SCAN
    assert b.step(np.zeros(0, np.float32), G, 0.35).reason == UNUSABLE_SCAN
    pa = a.step(HOLD, G, 0.3).probabilities
    pb = b.step(HOLD, G, 0.4).probabilities
    np.testing.assert_array_equal(pa, pb)


def test_history_window_starts_as_the_first_scan_repeated(models: dict) -> None:
    policy = OnnxPolicy(models["history"][0])
    c = Controller(policy)
    c.step(HOLD, G, 0.0)
    assert policy.state is not None
    pre = policy.preprocess(HOLD, G).ranges
    # after one step: the window is [this scan, the repeated first scan] = HOLD twice
    np.testing.assert_allclose(policy.state.value[0, 0], pre, atol=1e-6)
    np.testing.assert_allclose(policy.state.value[0, 1], pre, atol=1e-6)
    cue = scans(1, 1)[0]
    c.step(cue, G, 0.1)
    np.testing.assert_allclose(policy.state.value[0, 0], policy.preprocess(cue, G).ranges)
    np.testing.assert_allclose(policy.state.value[0, 1], pre, atol=1e-6)


def test_predict_proba_of_a_stateful_policy_leaves_its_state(models: dict) -> None:
    policy = OnnxPolicy(models["esn"][0])
    c = Controller(policy)
    drive(c, scans(1, 3))
    saved = policy.state.value.copy() if policy.state is not None else None
    policy.predict_proba(np.stack([HOLD] * 4))
    assert policy.state is not None and saved is not None
    np.testing.assert_array_equal(policy.state.value, saved)
