"""studies/collision_diag.py: one short run of a model that collides, diagnosed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from harness.sector_model import write_sector_model
from studies.collision_diag import HISTORY, diagnose, main, split_name

# One simulated minute in a cluttered world under lds01: this seed gives two collisions.
WORLD, SEED, MINUTES, PROFILE = "gen:clutter:hard:2", 1, 1.0, "lds01"


@pytest.fixture(scope="module")
def forward_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The hand-weighted sector model with only forward classes: it never turns away."""
    out = tmp_path_factory.mktemp("forward_model")
    write_sector_model(out, classes=("forward", "forward_left"))
    return out


def test_split_name() -> None:
    assert split_name("forward") == ("forward", "")
    assert split_name("forward/stop_zone") == ("forward", "stop_zone")
    assert split_name("unusable_scan") == ("", "unusable_scan")


def test_every_collision_is_diagnosed_and_the_counts_agree(forward_model: Path) -> None:
    from aisra.settings import Settings
    from sim.engine import SimConfig, Simulator
    from sim.profile_cli import laser_config
    from sim.suite import DriverSpec, make_driver
    from sim.world import get_world

    # the sweep (on by default) off, so that the model collides and there is something to see
    bare = {"clearance_distance": 0.0}
    result = diagnose(
        forward_model,
        worlds=[WORLD],
        laser_profile=PROFILE,
        minutes=MINUTES,
        seed=SEED,
        settings=Settings().with_values(bare),
    )
    # the same run straight through the Simulator (suite seed + 100·world + run = SEED)
    sim = Simulator(get_world(WORLD), SimConfig(laser=laser_config(PROFILE)), seed=SEED)
    spec = DriverSpec("model", "model", str(forward_model), settings=bare)
    episode = sim.run(make_driver(spec, SEED), 60.0)
    assert episode.collisions >= 1
    (run,) = result["per_run"]
    assert run["collisions"] == run["diagnosed"] == episode.collisions
    assert run["stuck"] == episode.interventions - episode.collisions
    rows, s = result["collisions"], result["summary"]
    assert s["collisions"] == len(rows) == episode.collisions
    assert s["dark"] == episode.dark_collisions
    assert sum(s["last_class"].values()) == len(rows)
    assert [r["t"] for r in rows] == [
        round(e.t, 2) for e in episode.events if e.kind == "collision"
    ]
    for r in rows:
        assert r["class"] in ("forward", "forward_left") and r["reason"] in ("", "stop_zone")
        assert -180.0 <= r["contact_bearing_deg"] <= 180.0
        assert r["outside_stop_sector"] == (abs(r["contact_bearing_deg"]) > 30.0)
        assert 1 <= len(r["valid_per_scan"]) == len(r["classes_per_scan"]) <= HISTORY
        assert all(0 <= v <= r["obstacle_beams"] for v in r["valid_per_scan"])
        assert r["classes_per_scan"][-1].split("/")[0] == r["class"]
    for key in ("forward_motion", "stop_zone_or_front_blind_acted", "outside_stop_sector"):
        assert 0 <= s[key] <= len(rows)
    assert s["obstacle_invalid_in_last_scan"] <= s["obstacle_few_valid_in_last_scan"] <= len(rows)
    outside = [abs(r["contact_bearing_deg"]) for r in rows if r["outside_stop_sector"]]
    assert s["outside_stop_sector_deg"] == ([min(outside), max(outside)] if outside else None)
    both = s["invalid_last_valid_before"]
    assert both <= min(s["obstacle_invalid_in_last_scan"], s["obstacle_valid_in_previous_scans"])


def test_cli_writes_the_report(forward_model: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "diag.json"
    argv = ["--model", str(forward_model), "--worlds", WORLD, "--laser-profile", PROFILE]
    argv += ["--seed", str(SEED), "--minutes", "0.5", "--quiet", "--json", str(out)]
    assert main(argv) == 0
    report = json.loads(out.read_text())
    n = report["summary"]["collisions"]
    assert capsys.readouterr().out.startswith(f"{n} collisions ")
    assert n == sum(r["collisions"] for r in report["per_run"]) == len(report["collisions"])


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--worlds", "gen:nowhere:easy:1"], "nowhere"),
        (["--params-file", "no-such.yaml"], "no such parameter file"),
        (["--laser-profile", "no-such-profile"], "no-such-profile"),
        (["--worlds", ","], "no world"),
    ],
)
def test_bad_input_is_one_line_and_status_2(forward_model, capsys, extra, message) -> None:
    assert main(["--model", str(forward_model), "--minutes", "0.1", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err


def test_settings_reach_the_controller_and_the_report(forward_model: Path, tmp_path) -> None:
    from aisra.settings import Settings

    settings = Settings().with_values({"stop_distance": 0.3, "stop_half_angle": 0.7})
    result = diagnose(forward_model, worlds=[WORLD], minutes=0.2, seed=SEED, settings=settings)
    assert result["settings"] == {"stop_distance": 0.3, "stop_half_angle": 0.7}
    (run,) = result["per_run"]
    assert set(run["controller"]) >= {"scans", "unusable", "stop_zone", "clearance"}
    assert run["controller"]["scans"] == 60  # 0.2 min at 5 Hz
    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    stop_distance: 0.3\n", encoding="utf-8")
    out = tmp_path / "diag.json"
    argv = ["--model", str(forward_model), "--worlds", WORLD, "--minutes", "0.1", "--quiet"]
    assert main([*argv, "--params-file", str(path), "--smoothing", "2", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["settings"] == {"stop_distance": 0.3, "smoothing": 2}


def test_not_a_model_directory(tmp_path: Path, capsys) -> None:
    assert main(["--model", str(tmp_path), "--worlds", "room"]) == 2
    assert "no model.json" in capsys.readouterr().err
