"""``aisra-sim drive --snapshots``: the safety layer's shapes at chosen moments (sim.snapshots).

The recorder sees the model's decisions through :class:`sim.drive.PolicyDriver`, on the
committed hand-weighted model (tests/sim/test_sim_drive.py), without the clearance memory:
``forward``'s scene with one return at 45°, 0.15 m is blocked by the clearance sweep; at 0°,
0.15 m by the stop zone. The moments it
picks are those where the monitor acted, each reason in turn, then plain driving.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from aisra.labels import CLASS_NAMES
from aisra.safety_geometry import safety_shapes
from aisra.scan import ScanGeometry
from aisra.settings import Settings
from sim.cli import main
from sim.drive import PolicyDriver
from sim.engine import Episode
from sim.plot import plot_episodes
from sim.snapshots import SnapshotRecorder
from sim.world import get_world

SECTOR_MODEL = Path(__file__).resolve().parents[1] / "fixtures" / "sector_model"
G360 = ScanGeometry(0.0, 2 * math.pi / 360, 360, 0.12, 3.5)
# each scan on its own: no remembered returns for the sweep
NO_MEMORY = Settings(clearance_memory=0.0)


def scene(name: str = "forward", **beams: float) -> np.ndarray:
    r = np.full(360, 2.5, dtype=np.float32)
    centre = 20 + 40 * CLASS_NAMES.index(name)
    r[centre - 12 : centre + 13] = 0.8
    for beam, value in beams.items():
        r[int(beam[1:])] = value
    return r


def episode(n: int) -> Episode:
    """An episode whose scan ``i`` was at x = i m, facing +y."""
    traj = np.array([(0.2 * i, float(i), 1.0, math.pi / 2) for i in range(n)])
    return Episode("room", "model", 0, 0.2 * n, traj, [0], [], 0.0, 0.0, 0.0, {})


def drive(scans: list[np.ndarray], every: int = 1000) -> tuple[PolicyDriver, SnapshotRecorder]:
    recorder = SnapshotRecorder(every=every)
    driver = PolicyDriver(SECTOR_MODEL, NO_MEMORY, recorder)
    driver.reset()
    for r in scans:
        driver.decide(r, G360)
    return driver, recorder


def test_the_recorder_keeps_the_moments_the_safety_layer_acted() -> None:
    scans = [scene(), scene(b45=0.15), scene(), scene(b0=0.15), scene()]
    _, recorder = drive(scans)
    assert recorder.scans == 5
    kept = {i: shapes.reason for i, shapes in recorder.kept}
    assert kept == {0: "", 1: "clearance", 3: "stop_zone"}  # scan 0: every 1000th
    blocked = dict(recorder.kept)[1]
    assert blocked.blocked and blocked.sweep.size


def test_the_shapes_are_the_controllers_as_the_markers_draw_them() -> None:
    driver, recorder = drive([scene(b45=0.15)])
    ((_, kept),) = recorder.kept
    again = safety_shapes(driver.controller, driver.controller.stop())
    assert kept.stop_sector.tolist() == again.stop_sector.tolist()  # settings' stop sector
    assert kept.label.endswith("[clearance]")


def test_choose_takes_each_reason_in_turn_then_plain_driving_in_time_order() -> None:
    scans = [scene(b45=0.15)] * 3 + [scene()] * 6 + [scene(b0=0.15)] + [scene()] * 10
    _, recorder = drive(scans, every=5)
    ep = episode(len(scans))
    three = recorder.choose(ep, 3)
    # clearance (3 of them) first, then stop_zone (1), then clearance again
    assert [s.shapes.reason for s in three] == ["clearance", "clearance", "stop_zone"]
    assert [s.scan for s in three] == [0, 2, 9]
    # the pose is the trajectory's at that scan
    assert (three[2].x, three[2].y, three[2].yaw) == (9.0, 1.0, math.pi / 2)
    assert three[2].t == pytest.approx(1.8)
    six = recorder.choose(ep, 6)
    reasons = [s.shapes.reason for s in six]
    assert reasons.count("clearance") == 3 and reasons.count("stop_zone") == 1
    assert reasons.count("") == 2 and [s.scan for s in six] == sorted(s.scan for s in six)
    moved = six[0].shapes.moved(six[0].x, six[0].y, six[0].yaw)
    np.testing.assert_allclose(moved.stop_sector[0], [six[0].x, 1.0])
    assert recorder.choose(ep, 0) == []


def test_the_png_gets_a_row_of_zoomed_snapshots(tmp_path: Path) -> None:
    scans = [scene(b45=0.15), scene(), scene(b0=0.15)]
    _, recorder = drive(scans, every=1)
    ep = episode(len(scans))
    world = get_world("room")
    plain = plot_episodes(world, [ep], tmp_path / "plain.png")
    snaps = recorder.choose(ep, 2)
    shown = plot_episodes(world, [ep], tmp_path / "snaps.png", {"model": snaps})
    from PIL import Image

    with Image.open(plain) as a, Image.open(shown) as b:
        assert b.size[0] >= a.size[0] and b.size[1] > a.size[1] * 1.4  # a row below


def test_cli_drive_snapshots_writes_them_to_the_json_and_png(tmp_path: Path) -> None:
    out = tmp_path / "drive"
    argv = ["drive", "--model", str(SECTOR_MODEL), "--world", "room", "--minutes", "0.5"]
    argv += ["--no-reference", "--snapshots", "3", "-o", str(out), "--quiet"]
    assert main(argv) == 0
    report = json.loads((out / "drive.json").read_text())
    snaps = report["snapshots"]
    assert len(snaps) == 3
    assert [s["t"] for s in snaps] == sorted(s["t"] for s in snaps)
    for s in snaps:
        assert s["label"].count("\n") == 1 and 0.0 <= s["t"] <= 30.0
    assert (out / "trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--snapshots", "-1"], "--snapshots must be 0 (off) or a count"),
        (["--snapshots"], "--snapshots needs --model"),
    ],
)
def test_bad_snapshot_options_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    argv = ["drive", "--minutes", "0.1", "-o", str(tmp_path), *extra]
    if "-1" in extra:
        argv += ["--model", str(SECTOR_MODEL)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
