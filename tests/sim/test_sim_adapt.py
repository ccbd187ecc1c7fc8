"""sim.adapt: the human-gated takeovers and the node-side learner in the simulator."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aisra.policy import OnnxPolicy
from harness.sector_model import sector_beams, write_sector_model
from harness.synthetic import LDS01
from sim.adapt import GatedAdaptDriver, TakeoverRule, run_adapt
from sim.cli import main
from sim.driver import Command, ScriptedDriver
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
        accept_every=10,
    )
    none, lam = result["conditions"]
    assert none["forgetting"] is None and lam["forgetting"] == 0.99
    assert len(none["takeovers_per_minute"]) == 2 == len(lam["takeovers_per_minute"])
    assert lam["updates"] > 0 and lam["drift"] > 0
    assert "autonomy_pct" in lam["original_world_score"]
    # The node's replay by default (this model has no rehearsal buffer: nothing replayed) and
    # acceptance in blocks of 10.
    assert result["replay"] == 1 and result["accept_every"] == 10
    assert lam["rehearsal_scans"] == 0 == lam["replayed"]
    assert lam["kept"] + lam["undone"] == lam["updates"] // 10
    pair = lam["paired"]  # against the unadapted run over the same minutes, same start
    assert pair["takeovers_adapted"] == lam["takeovers"]
    assert pair["takeovers_unadapted"] == none["takeovers"]
    assert pair["takeovers_difference"] == lam["takeovers"] - none["takeovers"]
    assert pair["original_autonomy_difference"] == pytest.approx(
        lam["original_world_score"]["autonomy_pct"]
        - result["original_world_score_unadapted"]["autonomy_pct"]
    )
    saved = OnnxPolicy(tmp_path / "adapted_0.99")
    prov = saved.meta.training["adapted"]
    assert prov["forgetting"] == 0.99 and prov["simulated"] is True
    assert prov["updates"] == lam["updates"]
    assert np.isfinite(saved.step_proba(np.full(saved.meta.beams, 2.0, np.float32))).all()

    # adapt-plot: several results (here one, twice) → one PNG; a file that is not one → exit 2.
    (tmp_path / "adapt.json").write_text(json.dumps(result), encoding="utf-8")
    png = tmp_path / "mean.png"
    assert (
        main(
            [
                "adapt-plot",
                str(tmp_path / "adapt.json"),
                str(tmp_path / "adapt.json"),
                "-o",
                str(png),
            ]
        )
        == 0
    )
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = tmp_path / "bad.json"
    bad.write_text('{"model": "x"}', encoding="utf-8")
    assert main(["adapt-plot", str(bad), "-o", str(tmp_path / "no.png")]) == 2
    assert not (tmp_path / "no.png").exists()


class Stub:
    """A teacher that always commands ``command``."""

    name = "stub"

    def __init__(self, command: Command) -> None:
        self.command = command

    def reset(self) -> None:
        pass

    def decide(self, ranges: np.ndarray, geometry: object) -> Command:
        return self.command


@pytest.fixture(scope="module")
def sector_mlp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The hand-weighted MLP, adaptable: class k wins when its 25-beam sector is nearest."""
    pytest.importorskip("onnx")
    out = tmp_path_factory.mktemp("sector") / "model"
    write_sector_model(out, features=True)
    return out


LEFT = Command("left", 0.0, 1.0)
FORWARD = Command("forward", 0.15, 0.0)


def first_takeover(driver: GatedAdaptDriver, ranges: np.ndarray, scans: int) -> int | None:
    for i in range(scans):
        driver.decide(ranges, LDS01)
        if driver.takeovers:
            return i + 1
    return None


def test_the_outcome_rule_reacts_to_danger_and_stalls_not_to_disagreement(
    sector_mlp: Path,
) -> None:
    open_scan = np.full(360, 2.5, np.float32)  # all sectors alike: class 0, forward, drives on
    near = open_scan.copy()
    near[[*range(355, 360), *range(0, 6)]] = 0.25  # straight ahead, outside every class sector
    turn = open_scan.copy()
    turn[sector_beams("left")] = 0.5  # the left sector nearest: the model turns on the spot

    def driver(kind: str, teacher: Command = LEFT) -> GatedAdaptDriver:
        return GatedAdaptDriver(sector_mlp, Stub(teacher), adapt=True, rule=TakeoverRule(kind=kind))

    # The teacher disagrees all along: the old rule takes over after 3 scans, not the new one.
    assert first_takeover(driver("disagree"), open_scan, 30) == 3
    assert first_takeover(driver("outcome"), open_scan, 30) is None
    # About to hit something (forward, 0.25 m ahead): at once.
    assert first_takeover(driver("outcome"), near, 5) == 1
    # Not driving forward for 20 scans (spinning on the spot): on the 20th.
    assert first_takeover(driver("outcome"), turn, 40) == TakeoverRule().stall_scans
    # It hands back once the teacher has driven forward for resolve_scans (after min_hold).
    d = driver("outcome", FORWARD)
    assert first_takeover(d, near, 1) == 1  # the model's command of scan 1 went out
    for _ in range(5):  # scans 2–6: the 5th is min_hold and 5 forward in a row, handed back
        assert d.decide(near, LDS01).teacher is not None
    assert d.decide(open_scan, LDS01).teacher is None and len(d.takeovers) == 1
    # The teacher's scans were corrections of the MLP's readout (its last layer's input).
    assert d.policy.rls.updates == 5 and d.policy.corrections["forward"] == 5
    with pytest.raises(ValueError, match="rule must be one of"):
        TakeoverRule(kind="sometimes")


def test_the_teachers_command_goes_through_the_safety_monitor(sector_mlp: Path) -> None:
    """While the teacher drives, its command is the controller's source (TEACHER): the stop zone
    acts on it as on a person's teleop in the node; the label stays the teacher's."""
    from aisra.settings import Settings

    scan = np.full(360, 2.5, np.float32)
    scan[sector_beams("left")] = 0.5  # the model turns left on the spot
    scan[[*range(355, 360), *range(0, 6)]] = 0.15  # inside the stop zone (0.2 m)
    rule = TakeoverRule(disagree_scans=1)

    def driver(settings: Settings | None = None) -> GatedAdaptDriver:
        return GatedAdaptDriver(
            sector_mlp, Stub(FORWARD), adapt=False, rule=rule, settings=settings
        )

    d = driver()
    first = d.decide(scan, LDS01)  # the teacher disagrees: it takes over from the next scan
    assert first.teacher is None and first.name == "left" and d.takeovers == [0.0]
    stops = d.controller.stats.events["stop_zone"]
    cmd = d.decide(scan, LDS01)
    assert cmd.teacher == FORWARD and cmd.name == "forward"  # what the teacher would do
    # what went out: stopped, and turning away as the stop zone does with the sweep on
    assert (cmd.linear, abs(cmd.angular)) == (0.0, Settings().clearance_turn)
    assert d.controller.stats.events["stop_zone"] == stops + 1
    # with the stop zone and the sweep off (the settings reach the controller), the teacher's
    # command goes out
    d = driver(Settings().with_values({"stop_distance": 0.0, "clearance_distance": 0.0}))
    d.decide(scan, LDS01)
    cmd = d.decide(scan, LDS01)
    assert cmd.teacher == FORWARD and (cmd.linear, cmd.angular) == (0.15, 0.0)
