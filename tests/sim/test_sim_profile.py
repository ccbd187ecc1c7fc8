"""Laser profiles: estimation on hand-made bags whose statistics are known, the YAML round trip,
bad profile files, the simulated laser drawing from a profile, and the fit to a real Neato LDS."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from data_tools.bagwrite import BagWriter
from sim.beam_dropouts import DropoutModel, DropoutProcess, dark_grid, draw_masks
from sim.cli import main
from sim.engine import SimConfig, Simulator
from sim.laser import Laser, LaserConfig
from sim.profile import (
    LaserProfile,
    apply_profile,
    dump_profile,
    invalid_mask,
    load_profile,
    parse_profile,
    profile_from_bags,
    read_bag_scans,
    run_lengths,
    save_profile,
    scan_statistics,
)
from sim.world import World

T0 = 1_767_225_600 * 1_000_000_000
INC = math.radians(1.0)


def write_bag(
    path: Path, scans: np.ndarray, *, still: bool | None = None, period: float = 0.2
) -> Path:
    """``scans`` (n, 360) on /scan at ``period``; /odom at each scan when ``still`` is given
    (zero twist when True, moving when False)."""
    with BagWriter(path) as w:
        for i, r in enumerate(scans):
            t = T0 + round(i * period * 1e9)
            w.write_scan(
                "/scan",
                t,
                r,
                angle_min=0.0,
                angle_increment=INC,
                range_min=0.12,
                range_max=3.5,
                scan_time=period,
            )
            if still is not None:
                w.write_odom(
                    "/odom",
                    t + 1_000_000,
                    x=0.0,
                    y=0.0,
                    yaw=0.0,
                    linear=0.0 if still else 0.15,
                    angular=0.0 if still else 0.5,
                )
    return path


def test_run_lengths_and_invalid_mask_by_hand() -> None:
    m = np.array([[1, 1, 0, 1, 0, 0, 1, 1, 1], [0, 0, 0, 0, 0, 0, 0, 0, 1]], dtype=bool)
    assert sorted(run_lengths(m).tolist()) == [1, 1, 2, 3]
    r = np.array([0.0, np.nan, np.inf, -np.inf, 0.05, 0.12, 1.0, 3.5, 3.6])
    assert invalid_mask(r, 0.12, 3.5).tolist() == [1, 1, 1, 1, 1, 0, 0, 0, 1]


def test_dead_sector_dropout_rate_layout_rate_and_noise(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    n = 300
    scans = 2.0 + rng.normal(0.0, 0.02, size=(n, 360))
    drop = rng.random((n, 360)) < 0.2
    scans[drop] = 0.0
    scans[:, 100:120] = np.inf  # a fixed dead sector: beams 100–119
    bag = write_bag(tmp_path / "dead.bag", scans.astype(np.float32), still=True)
    p = profile_from_bags([bag], name="hand", dark_share=0.0)
    st = p.statistics
    assert st is not None
    assert st["scans"] == n and st["beams"] == 360
    assert st["always_invalid"]["beams"] == 20
    assert st["always_invalid"]["sectors_deg"] == [[99.5, 119.5]]
    assert p.model.dead_sectors_deg == ((99.5, 119.5),)
    want = (20 + 340 * 0.2) / 360
    assert st["invalid_share"] == pytest.approx(want, abs=0.005)
    # independent dropouts: persistence (dead beams aside) and onset are the rate itself
    live = np.r_[0:100, 120:360]
    shares = np.asarray(p.model.dropout_by_bearing)[live]
    assert float(shares.mean()) == pytest.approx(0.2, abs=0.01)
    assert st["onset"] == pytest.approx(0.2, abs=0.01)
    assert st["noise"]["std_m"] == pytest.approx(0.02, rel=0.05)
    assert p.scan_rate_hz == pytest.approx(5.0)
    assert p.layout == {
        "beams": 360,
        "angle_min_deg": 0.0,
        "angle_increment_deg": 1.0,
        "range_min_m": 0.12,
        "range_max_m": 3.5,
        "scan_time_s": 0.2,
    }
    # white dropouts: the fit finds no time correlation to speak of
    assert p.model.time_correlation <= 0.5
    # a simulated laser with the fitted model: the dead sector is dead, the rest at ~20 %
    masks = draw_masks(p.model, 400, beams=360, seed=1)
    assert masks[:, 100:120].all()
    assert float(masks[:, live].mean()) == pytest.approx(0.2, abs=0.02)


def test_no_noise_estimate_while_moving(tmp_path: Path) -> None:
    scans = np.full((50, 360), 1.5, dtype=np.float32)
    moving = read_bag_scans(write_bag(tmp_path / "m.bag", scans, still=False))
    assert moving.still is not None and not moving.still.any()
    st = scan_statistics([moving.ranges], range_min=0.12, range_max=3.5, still=[moving.still])
    assert st["noise"]["std_m"] is None
    none = read_bag_scans(write_bag(tmp_path / "n.bag", scans))
    assert none.still is None


def test_runs_of_a_known_length_and_persistence(tmp_path: Path) -> None:
    n, block, run = 40, 4, 5
    scans = np.full((n, 360), 1.0, dtype=np.float32)
    for i in range(n):
        b = i // block  # invalid runs of 5 beams, moved to new beams every 4 scans
        for k in range(5):
            start = 3 + 70 * k + 10 * (b % 6)
            scans[i, start : start + run] = 0.0
    bag = write_bag(tmp_path / "runs.bag", scans)
    st = profile_from_bags([bag], name="runs", dark_share=0.0).statistics
    assert st is not None
    runs = st["invalid_runs_beams"]
    assert (runs["count"], runs["median"], runs["p90"], runs["mean"]) == (5 * n, 5, 5, 5)
    # within a block every invalid beam stays invalid; from block to block none does
    within = n - n // block
    assert st["persistence"] == pytest.approx(within / (n - 1), abs=1e-4)
    assert st["invalid_share"] == pytest.approx(25 / 360, abs=1e-4)
    # the short invalid runs between returns at 1.0 m lie at 1.0 m: the 1.0–1.5 m bin
    by = st["invalid_by_range"]
    k = by["edges_m"].index(1.0)
    assert by["share"][k] == pytest.approx(25 / 360, abs=1e-4)
    assert by["bridged_share_of_invalid"] == 1.0


def test_spurious_far_returns_at_a_known_rate(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    n = 200
    scans = np.full((n, 360), 1.0, dtype=np.float32)
    for i in range(n):
        scans[i, rng.integers(360)] = 3.0
    st = profile_from_bags([write_bag(tmp_path / "sp.bag", scans)], name="s").statistics
    assert st is not None
    sp = st["spurious_far"]
    # one per scan, less those a return near them in the scan before or after confirms
    assert sp["share"] == pytest.approx(1 / 360 * (1 - 14 / 360), rel=0.08)
    assert sp["range_p05_m"] == pytest.approx(3.0) and sp["range_p95_m"] == pytest.approx(3.0)


def test_yaml_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    scans = np.full((60, 360), 2.0, dtype=np.float32)
    scans[rng.random(scans.shape) < 0.3] = 0.0
    scans[:, 200:210] = 0.0
    p = profile_from_bags([write_bag(tmp_path / "a.bag", scans, still=True)], name="rt")
    path = save_profile(p, tmp_path / "rt.yaml")
    q = load_profile(path)
    assert q == p
    assert dump_profile(q) == dump_profile(p)
    with pytest.raises(Exception, match="exists already"):
        save_profile(p, path)
    # the built-in profiles load by name
    assert load_profile("clean").model.is_clean
    lds = load_profile("lds01")
    assert lds.model.dead_sectors_deg and lds.model.time_correlation > 0.5


BAD = {
    "not_yaml.yaml": "model: [unclosed\n",
    "empty.yaml": "",
    "list.yaml": "- 1\n- 2\n",
    "format.yaml": "format: something/2\nname: x\nmodel: {}\n",
    "unknown.yaml": "format: aisra-laser-profile/1\nname: x\nmodel: {dropuot: 0.1}\n",
    "share.yaml": (
        "format: aisra-laser-profile/1\nname: x\nmodel:\n"
        "  dropout_by_bearing: {start_deg: 0, step_deg: 1, share: [0.2, 1.5]}\n"
    ),
    "sector.yaml": (
        "format: aisra-laser-profile/1\nname: x\nmodel: {dead_sectors_deg: [[30, 10]]}\n"
    ),
    "noname.yaml": "format: aisra-laser-profile/1\nmodel: {}\n",
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_profile_files_are_one_line_and_exit_2(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / name
    path.write_text(BAD[name])
    out = tmp_path / "x.bag"
    rc = main(["record", "--minutes", "0.05", "-o", str(out), "--laser-profile", str(path)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and str(path) in err and "laser profile" in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("spec", "words"),
    [("no_such.yaml", "no such laser profile file"), ("lds99", "unknown laser profile")],
)
def test_missing_or_unknown_profiles(
    spec: str, words: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc = main(["speed", "--seconds", "1", "--laser-profile", spec])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and words in err


def test_parse_profile_defaults_to_a_clean_model() -> None:
    p = parse_profile({"format": "aisra-laser-profile/1", "name": "c", "model": {}})
    assert p.model.is_clean and p.model.name == "c"
    cfg = apply_profile(LaserConfig(), p)
    assert cfg.dropout == 0.0 and cfg.noise_std == LaserConfig().noise_std


def square_room(size: int = 80) -> World:
    grid = np.zeros((size, size), dtype=bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    return World("square", grid, 0.05)


def test_simulated_laser_draws_dead_sectors_dark_surfaces_and_spurious_returns() -> None:
    room = square_room()
    model = DropoutModel(
        name="t",
        dead_sectors_deg=((10.0, 29.0),),
        dark_share=1.0,  # every wall is dark beyond 1.2 m
        dark_range_m=1.2,
        spurious_share=0.05,
        spurious_min_m=3.0,
        spurious_max_m=3.4,
    )
    laser = Laser(room, apply_profile(LaserConfig(noise_std=0.0), _profile(model)))
    true = laser.cast(1.0, 1.0, 0.0)
    rng = np.random.default_rng(0)
    scans = np.stack([laser.scan(1.0, 1.0, 0.0, rng) for _ in range(200)])
    spurious = (scans >= 3.0) & (scans <= 3.4)
    other = (true < 2.9) | (true > 3.5)  # beams whose true return cannot look spurious
    assert float(spurious[:, other].mean()) == pytest.approx(0.05, abs=0.01)
    kept = np.where(spurious, np.nan, scans)
    assert np.all((kept[:, 10:30] == 0.0) | np.isnan(kept[:, 10:30]))  # the dead sector
    # dark walls: nothing beyond 1.2 m (but spurious returns), everything nearer exactly
    far = true > 1.2
    assert np.all((kept[:, far] == 0.0) | np.isnan(kept[:, far]))
    live = true <= 1.2
    live[10:30] = False
    assert live.sum() > 50
    ok = ~np.isnan(kept[:, live])
    np.testing.assert_allclose(kept[:, live][ok], np.broadcast_to(true[live], ok.shape)[ok])


def _profile(model: DropoutModel) -> LaserProfile:
    return LaserProfile(name=model.name, model=model)


def test_field_share_persistence_and_determinism() -> None:
    share = tuple(0.3 if 180 <= b < 270 else 0.1 for b in range(360))
    slow = DropoutModel(dropout_by_bearing=share, time_correlation=0.95, bearing_correlation_deg=4)
    fast = DropoutModel(dropout_by_bearing=share, time_correlation=0.0, bearing_correlation_deg=4)
    a = draw_masks(slow, 3000, seed=7)
    np.testing.assert_array_equal(a, draw_masks(slow, 3000, seed=7))
    assert not np.array_equal(a, draw_masks(slow, 3000, seed=8))
    assert float(a[:, 180:270].mean()) == pytest.approx(0.3, abs=0.04)
    assert float(a[:, :180].mean()) == pytest.approx(0.1, abs=0.03)

    def persistence(m: np.ndarray) -> float:
        return float((m[1:] & m[:-1]).sum() / m[:-1].sum())

    b = draw_masks(fast, 3000, seed=7)
    assert persistence(a) > 0.6 and persistence(b) < 0.3
    # contiguous in bearing: runs much longer than independent beams would give
    assert float(np.median(run_lengths(b))) >= 3
    # one scan at a time (the laser's path) draws the same process as many at once
    p1 = DropoutProcess(slow, np.radians(np.arange(360)))
    rng = np.random.default_rng(3)
    one = np.stack([p1.draw(rng) for _ in range(5)])
    p2 = DropoutProcess(slow, np.radians(np.arange(360)))
    np.testing.assert_array_equal(one, p2.draw_many(5, np.random.default_rng(3)))


def test_laser_profile_cli_and_record_with_it(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    scans = np.full((50, 360), 1.0, dtype=np.float32)
    scans[:, 0:15] = 0.0
    bag = write_bag(tmp_path / "in.bag", scans)
    out = tmp_path / "mine.yaml"
    assert main(["laser-profile", str(bag), "-o", str(out), "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["name"] == "mine" and summary["always_invalid_beams"] == 15
    assert main(["laser-profile", str(bag), "-o", str(out)]) == 2  # never overwritten
    assert "exists already" in capsys.readouterr().err
    assert main(["laser-profile", str(tmp_path / "nope.bag"), "-o", str(tmp_path / "b.yaml")]) == 2
    rec = tmp_path / "sim.bag"
    args = ["record", "--minutes", "0.2", "--seed", "2", "-o", str(rec), "--quiet"]
    assert main([*args, "--laser-profile", str(out)]) == 0
    assert json.loads(capsys.readouterr().out)["laser_profile"] == str(out)
    got = read_bag_scans(rec)
    assert (got.ranges[:, 0:15] == 0.0).all()  # the dead sector made it into the bag
    assert (got.ranges[:, 20:340] > 0).mean() > 0.5


def test_drive_takes_a_profile(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "d"
    rc = main(
        [
            *("drive", "--world", "room", "--minutes", "0.1", "-o", str(out), "--quiet"),
            *("--laser-profile", "lds01"),
        ]
    )
    assert rc == 0
    report = json.loads((out / "drive.json").read_text())
    laser = report["sim"]["laser"]
    assert laser["dropout_model"]["name"] == "lds01" and laser["dropout"] == 0.0


def test_fit_to_the_real_neato_recording(real_bag) -> None:  # type: ignore[no-untyped-def]
    """The statistics of simulated scans with the profile fitted to the Neato's recording match
    the recording's: 2 simulated minutes of the scripted driver in a closed 3.5 m room with the
    recording's range_max (5 m), so every beam hits a wall within range and every invalid
    return comes from the sensor model."""
    from sim.driver import ScriptedDriver

    bag = real_bag("neato_keyboard_ros2")
    profile = profile_from_bags([bag], name="lds01")
    real = profile.statistics
    assert real is not None
    assert real["beams"] == 361 and real["invalid_share"] == pytest.approx(0.66, abs=0.01)
    # the shipped profile is this fit
    assert load_profile("lds01").model == profile.model

    grid = np.zeros((70, 70), dtype=bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    grid[15:23, 20:28] = grid[45:50, 45:57] = grid[48:52, 12:16] = True
    world = World("closed", grid, 0.05)
    laser = LaserConfig(range_max=5.0)
    clean = Simulator(world, SimConfig(laser=apply_profile(laser, load_profile("clean"))))
    assert (clean.scan() > 0).all()  # the clean laser: no invalid return in this room
    sim = Simulator(world, SimConfig(laser=apply_profile(laser, profile)), seed=3)

    class Keep:
        def __init__(self) -> None:
            self.scans: list[np.ndarray] = []

        def on_scan(self, t, ranges, cmd, pose) -> None:  # type: ignore[no-untyped-def]
            self.scans.append(ranges.copy())

        def on_step(self, *a) -> None:  # type: ignore[no-untyped-def]
            pass

    keep = Keep()
    sim.run(ScriptedDriver(seed=3), 120.0, observer=keep)
    got = scan_statistics([np.stack(keep.scans)], range_min=0.12, range_max=5.0)
    # the tolerances stated in docs/studies/2026-12-13-laser-profile-fit.md
    assert got["invalid_share"] == pytest.approx(real["invalid_share"], abs=0.04)
    assert got["persistence"] == pytest.approx(real["persistence"], abs=0.03)
    assert got["onset"] == pytest.approx(real["onset"], abs=0.03)
    rr, gr = real["invalid_runs_beams"], got["invalid_runs_beams"]
    assert abs(gr["median"] - rr["median"]) <= 1
    assert gr["p90"] == pytest.approx(rr["p90"], rel=0.25)
    assert abs(got["always_invalid"]["beams"] - real["always_invalid"]["beams"]) <= 4


def test_suite_takes_a_profile(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    base = ["suite", "--worlds", "room", "--runs", "1", "--minutes", "0.05", "--quiet"]
    base += ["--drivers", "baseline", "--jobs", "1"]
    assert main([*base, "--laser-profile", "lds99", "-o", str(tmp_path / "x")]) == 2
    assert "unknown laser profile" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    assert main([*base, "--laser-profile", "lds01", "-o", str(tmp_path / "s")]) == 0
    report = json.loads((tmp_path / "s" / "suite.json").read_text())
    assert report["sim"]["laser"]["dropout_model"]["name"] == "lds01"


def test_glancing_surfaces_return_nothing_beyond_the_angle() -> None:
    # One wall within range: the bottom one, its face at y = 0.05 m, 0.5 m below the laser (the
    # others are 4.95 m or more away, beyond 3.5 m). Beam θ hits it at 0.5 / |sin θ| with an
    # incidence angle φ to its normal, cos φ = |sin θ|.
    grid = np.zeros((200, 200), dtype=bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    world = World("wall", grid, 0.05)
    theta = np.radians(np.arange(360.0))
    cos_phi = np.abs(np.sin(theta))
    on_wall = (np.sin(theta) < 0) & (0.5 / np.maximum(cos_phi, 1e-9) <= 3.5)
    steep = on_wall & (cos_phi > math.cos(math.radians(59)))  # φ < 59°: returns
    glancing = on_wall & (cos_phi < math.cos(math.radians(61)))  # φ > 61°: nothing
    model = DropoutModel(name="g", glancing_deg=60.0, glancing_share=1.0)
    laser = Laser(world, apply_profile(LaserConfig(noise_std=0.0, dropout=0.0), _profile(model)))
    true = laser.cast(5.0, 0.55, 0.0)
    np.testing.assert_allclose(true[on_wall], 0.5 / cos_phi[on_wall], atol=1e-9)
    assert np.isinf(true[~on_wall]).all()
    scan = laser.scan(5.0, 0.55, 0.0, np.random.default_rng(0))
    assert steep.sum() > 100 and glancing.sum() > 30
    np.testing.assert_allclose(scan[steep], true[steep], rtol=1e-6)
    assert (scan[glancing] == 0.0).all()
    # Turned by 90°, the same beams by bearing relative to the wall behave the same.
    turned = laser.scan(5.0, 0.55, math.pi / 2, np.random.default_rng(0))
    assert (turned[np.roll(steep, -90)] > 0).all()
    assert (turned[np.roll(glancing, -90)] == 0).all()
    # A share: each glancing return is lost with that probability, no steep one ever.
    half = DropoutModel(name="h", glancing_deg=60.0, glancing_share=0.5)
    laser = Laser(world, apply_profile(LaserConfig(noise_std=0.0, dropout=0.0), _profile(half)))
    rng = np.random.default_rng(1)
    scans = np.stack([laser.scan(5.0, 0.55, 0.0, rng) for _ in range(100)])
    assert (scans[:, steep] > 0).all()
    assert float((scans[:, glancing] == 0).mean()) == pytest.approx(0.5, abs=0.05)


def test_glancing_round_trip_and_bad_values(tmp_path: Path) -> None:
    src = tmp_path / "g.yaml"
    src.write_text(
        "format: aisra-laser-profile/1\nname: g\nmodel:\n"
        "  glancing: {angle_deg: 72.5, share: 0.4}\n  dead_sectors_deg: [[10, 20]]\n"
    )
    p = load_profile(src)
    assert p.model.glancing_deg == 72.5 and p.model.glancing_share == 0.4
    assert not p.model.is_clean
    again = load_profile(save_profile(p, tmp_path / "again.yaml"))
    assert again == p
    assert "glancing: {angle_deg: 72.5, share: 0.4}" in dump_profile(again)
    assert load_profile("lds01").model.glancing_share == 0.0  # off unless a profile says so
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: aisra-laser-profile/1\nname: b\nmodel: {glancing: {angle_deg: 120}}\n")
    with pytest.raises(Exception, match=r"model.glancing.angle_deg must be in \[0, 90\]"):
        load_profile(bad)


def test_collisions_with_dark_surfaces_are_counted_apart() -> None:
    """A robot driving straight hits a wall: a dark one (the profile's dark tiles) counts as a
    dark collision, a plain one does not; the laser's dark tiles decide which."""
    from sim.driver import Command
    from sim.engine import Pose

    class Forward:
        name = "forward"

        def reset(self) -> None:
            pass

        def decide(self, ranges: np.ndarray, geometry: object) -> Command:
            return Command("forward", 0.2, 0.0)

    room = square_room()  # 4 × 4 m, walls one cell thick
    counts = {}
    for share in (0.0, 1.0):
        model = DropoutModel(name="d", dark_share=share, dark_range_m=0.5)
        cfg = SimConfig(laser=apply_profile(LaserConfig(), _profile(model)), stuck_seconds=0)
        sim = Simulator(room, cfg, seed=0)
        sim.pose = Pose(2.0, 2.0, 0.0)
        ep = sim.run(Forward(), 20.0)
        assert ep.collisions >= 1
        counts[share] = (ep.collisions, ep.dark_collisions, ep.score()["dark_collisions"])
    assert counts[0.0][1] == 0 and counts[0.0][2] == 0
    assert counts[1.0][1] == counts[1.0][0] == counts[1.0][2]
    # half the tiles dark: the flag follows the tile that was touched
    model = DropoutModel(name="d", dark_share=0.5, dark_range_m=0.5, dark_seed=3)
    laser = Laser(room, apply_profile(LaserConfig(), _profile(model)))
    dark = dark_grid(room.occupied, room.resolution, model)
    ys = np.arange(0.3, 3.7, 0.05)
    touched = [laser.dark_within(3.85, y, 0.105) for y in ys]  # against the east wall
    reach = math.sqrt(0.105**2 - 0.1**2)  # the disc reaches the wall's face (x 3.95) this far
    rows = [(math.floor((y - reach) / 0.05), math.floor((y + reach) / 0.05)) for y in ys]
    want = [bool(dark[lo : hi + 1, -1].any()) for lo, hi in rows]
    assert touched == want and any(touched) and not all(touched)
