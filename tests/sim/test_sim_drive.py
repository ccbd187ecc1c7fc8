"""Closed-loop scoring of a model through aisra.control, and the aisra-sim CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from aisra.labels import CLASS_NAMES
from aisra.scan import ScanGeometry
from aisra.settings import Settings
from sim.cli import main
from sim.drive import PolicyDriver, reference_drivers, run_drivers, score_table
from sim.engine import Simulator
from sim.world import get_world

# The committed hand-weighted model (harness/sector_model.py): class k wins when the 25 beams
# within 12° of 20° + 40°·k are the nearest; its velocities are aisra.labels.DEFAULT_VELOCITIES.
SECTOR_MODEL = Path(__file__).resolve().parents[1] / "fixtures" / "sector_model"
G360 = ScanGeometry(0.0, 2 * math.pi / 360, 360, 0.12, 3.5)


def scene(name: str) -> np.ndarray:
    r = np.full(360, 2.5, dtype=np.float32)
    centre = 20 + 40 * CLASS_NAMES.index(name)
    r[centre - 12 : centre + 13] = 0.8
    return r


def test_policy_driver_names_and_commands_the_decision() -> None:
    driver = PolicyDriver(SECTOR_MODEL)
    cmd = driver.decide(scene("left"), G360)
    assert (cmd.name, cmd.linear, cmd.angular) == ("left", 0.0, 1.0)
    cmd = driver.decide(scene("forward_right"), G360)
    assert (cmd.name, cmd.linear, cmd.angular) == ("forward_right", 0.10, -0.8)
    near = scene("forward")
    near[0] = 0.15  # inside the stop zone: the class is kept, the forward part is not, and
    cmd = driver.decide(near, G360)  # with the sweep on the robot turns away in place
    assert (cmd.name, cmd.linear, abs(cmd.angular)) == ("forward/stop_zone", 0.0, 1.0)
    cmd = driver.decide(np.full(360, np.nan, np.float32), G360)
    assert (cmd.name, cmd.linear, cmd.angular) == ("unusable_scan", 0.0, 0.0)


def test_policy_driver_uses_its_settings_and_resets_with_the_simulator() -> None:
    settings = Settings().with_values({"linear_scale": 0.5, "smoothing": 3})
    voting, fresh = PolicyDriver(SECTOR_MODEL, settings), PolicyDriver(SECTOR_MODEL, settings)
    for d in (voting, fresh):
        assert d.decide(scene("forward"), G360).linear == pytest.approx(0.075)
        d.decide(scene("forward"), G360)
    assert voting.decide(scene("left"), G360).name == "forward"  # outvoted 2 to 1
    fresh.reset()  # what the simulator calls after an intervention: the vote starts afresh
    assert fresh.decide(scene("left"), G360).name == "left"
    # Driving the simulator's own sensor (resampled onto the model's grid) gives commands the
    # controller can give: a class velocity, or zero linear with a reason.
    sim = Simulator(get_world("corridor"), seed=3)
    driver = PolicyDriver(SECTOR_MODEL)
    velocities = {(0.15, 0.0), (-0.10, 0.0), (0.0, 1.0), (0.0, -1.0), (0.10, 0.8), (0.10, -0.8),
                  (-0.08, 0.8), (-0.08, -0.8), (0.0, 0.0)}  # fmt: skip
    for _ in range(20):
        cmd = driver.decide(sim.scan(), sim.geometry)
        cls, _, reason = cmd.name.partition("/")
        assert cls in CLASS_NAMES
        if reason:
            assert (reason, cmd.linear) == ("stop_zone", 0.0)
        else:
            assert (cmd.linear, cmd.angular) in velocities


def test_short_drive_score_is_deterministic(sim_model) -> None:
    world = get_world("corridor")
    runs = [
        run_drivers(world, [PolicyDriver(sim_model), *reference_drivers(4)], minutes=0.5, seed=4)
        for _ in range(2)
    ]
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a.trajectory, b.trajectory)
        assert [(e.t, e.kind) for e in a.events] == [(e.t, e.kind) for e in b.events]
        sa, sb = a.score(), b.score()
        sa.pop("sim_speed_x")
        sb.pop("sim_speed_x")
        assert sa == sb
    model, scripted, baseline = runs[0]
    assert model.elapsed == scripted.elapsed == 30.0
    # same seed, same start: every driver begins on the same pose
    np.testing.assert_array_equal(model.trajectory[0], scripted.trajectory[0])
    np.testing.assert_array_equal(model.trajectory[0], baseline.trajectory[0])
    assert scripted.collisions == 0
    table = score_table([e.score() for e in runs[0]])
    assert "autonomy (%)" in table and "model" in table and "baseline" in table


def test_cli_drive_writes_json_and_png(tmp_path, sim_model, capsys) -> None:
    out = tmp_path / "drive"
    code = main(
        [
            "drive",
            "--model",
            str(sim_model),
            "--world",
            "house",
            "--minutes",
            "0.5",
            "--seed",
            "2",
            "-o",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    report = json.loads((out / "drive.json").read_text())
    assert set(report["results"]) == {"model", "scripted", "baseline"}
    model = report["results"]["model"]
    assert model["elapsed_s"] == 30.0
    assert 0.0 <= model["autonomy_pct"] <= 100.0
    assert (model["autonomy_pct"] == 100.0) == (model["interventions"] == 0)
    assert len(report["events"]["model"]) == model["interventions"]
    assert report["through"] == "aisra.control.Controller"
    assert (out / "trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "closed-loop score in world 'house'" in capsys.readouterr().out


def test_cli_record_and_map(tmp_path, capsys) -> None:
    bag = tmp_path / "demo.mcap"
    assert (
        main(["record", "--world", "corridor", "--minutes", "0.2", "-o", str(bag), "--quiet"]) == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert summary["messages"]["scan"] == 60 and summary["collisions"] == 0
    assert sum(summary["labels"].values()) == 60
    assert main(["map", "--world", "room", "-o", str(tmp_path / "room.yaml")]) == 0
    assert (
        main(
            [
                "drive",
                "--world",
                str(tmp_path / "room.yaml"),
                "--minutes",
                "0.2",
                "-o",
                str(tmp_path / "d"),
                "--quiet",
            ]
        )
        == 0
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["drive", "--world", "moon"], "unknown world 'moon'"),
        (["drive", "--model", "/nonexistent/model"], "model.json"),
        (["drive", "--ros"], "--ros needs --model"),
        (["record", "-o", "{out}", "--minutes", "0.1"], "exists already"),
    ],
)
def test_cli_errors_are_one_line_and_status_2(tmp_path, capsys, argv, message) -> None:
    existing = tmp_path / "there.bag"
    existing.write_bytes(b"")
    argv = [a.replace("{out}", str(existing)) for a in argv]
    code = main(
        [*argv, "--quiet"] if argv[0] == "record" else [*argv, "-o", str(tmp_path / "o"), "--quiet"]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "drive.json").exists()


def test_speed_reports_positive_figures(capsys) -> None:
    assert main(["speed", "--world", "corridor", "--seconds", "5", "--quiet"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["scans"] == 25
    assert result["scan_ms"] > 0 and result["laser_only_x"] > 0 and result["closed_loop_x"] > 0


def test_the_robot_side_core_does_not_import_the_simulator() -> None:
    import subprocess
    import sys

    code = (
        "import sys, aisra, aisra.control, aisra.policy, aisra.scan, aisra.labels\n"
        "bad = [m for m in sys.modules if m.startswith(('sim', 'matplotlib', 'rosbags'))]\n"
        "assert not bad, bad\n"
        "import sim.cli\n"  # the CLI itself loads the heavy parts only when used
        "bad = [m for m in sys.modules if m.startswith(('matplotlib', 'rosbags', 'scipy'))]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
