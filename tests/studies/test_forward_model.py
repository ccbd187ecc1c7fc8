"""studies.forward_model: the learned forward model against the baselines, its export, parity."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aisra.atomic import write_json
from aisra.errors import ModelError
from aisra.policy import OnnxPolicy
from studies.forward_eval import simulate
from studies.forward_model import (
    FORWARD_ESN,
    FORWARD_SCHEMA_VERSION,
    ESNForward,
    MLPForward,
    OnnxForward,
    block_split,
    evaluate,
    export,
    from_bag,
    load_forward,
    plot_errors,
    rollouts,
    rotation_agreement,
)

pytest.importorskip("torch")

SECTOR_MODEL = Path(__file__).resolve().parents[1] / "fixtures" / "sector_model"  # a policy


@pytest.fixture(scope="module")
def sim_split():
    seq = simulate("house", 480.0, seed=3)
    return block_split(seq, block_seconds=20.0)


@pytest.fixture(scope="module")
def fitted(sim_split) -> ESNForward:
    train, _ = sim_split
    return ESNForward(units=150, seed=0).fit([train])


def test_held_out_blocks_do_not_overlap_training(sim_split) -> None:
    train, test = sim_split
    assert len(test) > 300 and len(train) > 3 * len(test) - 50
    # no held-out scan is in the training rows
    tr = {row.tobytes() for row in train.scans.astype(np.float32)}
    assert not any(row.tobytes() in tr for row in test.scans.astype(np.float32))


def test_learned_model_beats_copy_on_held_out_simulated_driving(sim_split, fitted) -> None:
    _, test = sim_split
    res = evaluate([test], {"esn": fitted}, horizons=(1, 5, 10))
    for h in ("1", "5", "10"):
        assert res["esn"][h]["median_m"] < res["copy"][h]["median_m"], h
        assert res["esn"][h]["mean_m"] < res["copy"][h]["mean_m"], h
    # the geometric baseline is the one to beat (and, on this data, it is not beaten)
    assert res["rigid"]["1"]["median_m"] < res["copy"]["1"]["median_m"]


def test_rls_readout_is_the_online_least_squares_and_beats_copy(sim_split) -> None:
    train, test = sim_split
    train = train.take(np.arange(len(train)) < 1000)  # RLS is one sample at a time: keep it small
    # never forgetting, on-line RLS reaches the ridge solution (up to the bias, which RLS's
    # prior also penalises): the same predictions to within millimetres
    ridge = ESNForward(units=60, seed=2).fit([train])
    rls = ESNForward(units=60, seed=2, readout="rls", forgetting=1.0).fit([train])
    x = ridge.states(test)[:200]
    s, c = test.scans[:200], test.commands[:200]
    assert np.abs(ridge.readout(x, s, c) - rls.readout(x, s, c)).max() < 0.01
    forgetful = ESNForward(units=60, seed=2, readout="rls", forgetting=0.999).fit([train])
    assert not np.allclose(forgetful.W_out_, rls.W_out_, atol=1e-4)
    res = evaluate([test], {"rls": forgetful}, horizons=(1, 5))
    for h in ("1", "5"):
        assert res["rls"][h]["median_m"] < res["copy"][h]["median_m"], h


def test_small_network_beats_copy_and_is_compared_with_rigid(sim_split) -> None:
    train, test = sim_split
    mlp = MLPForward(hidden=(64,), epochs=15, base_kind="copy", target_clip=0.3).fit([train])
    hybrid = MLPForward(hidden=(64,), epochs=15).fit([train])
    res = evaluate([test], {"mlp": mlp, "mlp+rigid": hybrid}, horizons=(1, 5))
    for h in ("1", "5"):
        assert res["mlp"][h]["median_m"] < res["copy"][h]["median_m"], h
    # on the rigid base it stays near the geometry (it learns a clipped correction)
    assert res["mlp+rigid"]["1"]["median_m"] < res["copy"]["1"]["median_m"]
    assert abs(res["mlp+rigid"]["1"]["median_m"] - res["rigid"]["1"]["median_m"]) < 0.01
    # stateless: a rollout's step 2 is the network on its own step-1 prediction
    pred, t0 = rollouts(mlp, test, 2)
    k = 5
    none = np.zeros((1, 0))
    s1 = mlp.readout(none, test.scans[t0[k] : t0[k] + 1], test.commands[t0[k] : t0[k] + 1])
    s2 = mlp.readout(none, s1, test.commands[t0[k] + 1 : t0[k] + 2])
    np.testing.assert_allclose(pred[1, k], s2[0])


def test_rollouts_feed_back_their_own_predictions(sim_split, fitted) -> None:
    _, test = sim_split
    pred, t0 = rollouts(fitted, test, 3)
    assert pred.shape == (3, len(t0), test.scans.shape[1])
    # step 2 from each start is the model applied to its own step-1 prediction, not the truth
    x = np.zeros((1, fitted.units))
    i = int(np.flatnonzero(test.starts)[1])  # a segment start: zero state before it
    k = int(np.flatnonzero(t0 == i)[0])
    x = fitted.update(x, test.scans[i : i + 1], test.commands[i : i + 1])
    s1 = fitted.readout(x, test.scans[i : i + 1], test.commands[i : i + 1])
    np.testing.assert_allclose(pred[0, k], s1[0])
    x = fitted.update(x, s1, test.commands[i + 1 : i + 2])
    s2 = fitted.readout(x, s1, test.commands[i + 1 : i + 2])
    np.testing.assert_allclose(pred[1, k], s2[0])


@pytest.mark.parametrize("base", ["copy", "rigid"])
def test_export_parity_over_fed_back_sequences(tmp_path: Path, sim_split, base: str) -> None:
    train, test = sim_split
    model = ESNForward(units=80, base_kind=base, target_clip=0.1 if base == "rigid" else 0.3)
    model.fit([train])
    meta = export(model, tmp_path / "fwd", test)
    assert meta["parity"]["max_abs_diff_m"] <= 1e-3 and meta["parity"]["steps_fed_back"] == 25
    on_disk = json.loads((tmp_path / "fwd" / "model.json").read_text())
    assert on_disk["kind"] == FORWARD_ESN and on_disk["base"] == base
    assert "not a policy" in on_disk["what"]
    runner = load_forward(tmp_path / "fwd")
    assert isinstance(runner, OnnxForward)
    # the policy loader refuses it by kind
    with pytest.raises(ModelError, match="forward model of the laser"):
        OnnxPolicy(tmp_path / "fwd")
    # the state really is carried: the same scan and command twice give different predictions
    s, c = test.scans[10], test.commands[10]
    a = runner.step(s, *c)
    b = runner.step(s, *c)
    runner.reset()
    assert np.array_equal(runner.step(s, *c), a) and not np.array_equal(a, b)


def test_rotation_agreement_tells_a_motion_source_that_does_not_turn_the_laser(
    sim_split,
) -> None:
    _, test = sim_split
    good = rotation_agreement(test)
    assert good["correlation"] > 0.9 and 0.8 < good["slope"] < 1.2
    # the same scans with the commands of other moments: no agreement
    shuffled = test.take(np.ones(len(test), dtype=bool))
    shuffled.commands = np.random.default_rng(0).permutation(test.commands)
    bad = rotation_agreement(shuffled)
    assert abs(bad["correlation"]) < 0.3 and abs(bad["slope"]) < 0.3


def test_error_plot_is_written(tmp_path: Path, sim_split) -> None:
    _, test = sim_split
    res = evaluate([test], None, horizons=(1, 2, 5))
    path = plot_errors({"sim": res}, tmp_path / "err.png")
    assert path.stat().st_size > 5000 and path.read_bytes()[:4] == b"\x89PNG"


def test_real_recording_with_odometry_gives_a_sequence(real_bag) -> None:
    seq = from_bag(real_bag("hokuyo_teleop_odom.bag"), "odom")
    assert len(seq) > 400 and seq.scans.shape[1] == 360
    assert seq.range_max == pytest.approx(5.6)
    assert np.abs(seq.commands[:, 0]).max() > 0.05  # it drove
    assert 0.05 < seq.period < 0.2
    train, test = block_split(seq, block_seconds=10.0)
    res = evaluate([test], {"esn": ESNForward(units=60).fit([train])}, horizons=(1, 5))
    assert res["copy"]["1"]["beams"] > 1000


def test_load_forward_refuses_a_policy_and_a_baseline_kind(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="not a forward model"):
        load_forward(SECTOR_MODEL)
    meta = {"schema_version": FORWARD_SCHEMA_VERSION, "kind": "forward_rigid", "beams": 360}
    write_json(tmp_path / "model.json", meta | {"period": 0.2, "range_max": 3.5})
    with pytest.raises(ModelError, match="only a learned forward model"):
        load_forward(tmp_path)
