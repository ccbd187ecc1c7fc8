"""sim.adapt: the human-gated takeovers and the node-side learner in the simulator."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from aisra.policy import OnnxPolicy
from sim.adapt import GatedAdaptDriver, TakeoverRule, run_adapt
from sim.driver import ScriptedDriver
from sim.engine import Simulator
from sim.world import get_world

pytest.importorskip("torch")

from harness.memory_model import train_memory_model


@pytest.fixture(scope="module")
def esn(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("esn") / "model"
    train_memory_model(out, "esn")
    return out


@pytest.mark.parametrize("adapt", [False, True])
def test_takeovers_teacher_drives_and_learning_only_with_adapt(esn: Path, adapt: bool) -> None:
    rule = TakeoverRule(disagree_scans=3, min_hold_scans=5, resolve_scans=5)
    d = GatedAdaptDriver(esn, ScriptedDriver(seed=1), adapt=adapt, forgetting=0.99, rule=rule)
    ep = Simulator(get_world("room"), seed=1).run(d, 60.0)
    assert d.scans == sum(ep.classes.values())
    assert d.takeovers and sum(d.per_minute(1.0)) == len(d.takeovers)
    # Every takeover lasts at least min_hold_scans (unless the run ends or a reset cuts it).
    assert d.teacher_scans >= rule.min_hold_scans * (len(d.takeovers) - 1 - ep.interventions)
    learnable = d.teacher_scans  # the memory model's classes are the teacher's main ones
    if adapt:
        assert 0 < d.policy.rls.updates <= learnable and d.policy.adapted
        assert sum(d.policy.corrections.values()) == d.policy.rls.updates
    else:
        assert d.policy.rls.updates == 0 and not d.policy.adapted


def test_run_adapt_reports_and_saves_loadable_models(esn: Path, tmp_path: Path) -> None:
    result = run_adapt(
        esn,
        get_world("room"),
        get_world("room"),
        minutes=2.0,
        lambdas=(0.99,),
        original_minutes=0.5,
        seed=2,
        out_dir=tmp_path,
    )
    none, lam = result["conditions"]
    assert none["forgetting"] is None and lam["forgetting"] == 0.99
    assert len(none["takeovers_per_minute"]) == 2 == len(lam["takeovers_per_minute"])
    assert lam["updates"] > 0 and lam["drift"] > 0
    assert "autonomy_pct" in lam["original_world_score"]
    saved = OnnxPolicy(tmp_path / "adapted_0.99")
    prov = saved.meta.training["adapted"]
    assert prov["forgetting"] == 0.99 and prov["simulated"] is True
    assert prov["updates"] == lam["updates"]
    assert np.isfinite(saved.step_proba(np.full(saved.meta.beams, 2.0, np.float32))).all()
