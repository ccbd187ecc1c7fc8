"""The benchmark's parts: the laser in open space and at other map resolutions, coverage on
hand-made paths, walkers and collision attribution, the explorer's memory, the statistics."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sim.coverage import COVER_RADIUS, coverage, disc_cells_area, reachable_cells
from sim.driver import Command
from sim.engine import COLLISION, WALKER_HIT, Simulator
from sim.laser import Laser, LaserConfig
from sim.suite_stats import mean_ci, paired, pooled_ratio_ci, wilson
from sim.walkers import Walker, Walkers, random_walkers
from sim.world import World, load_map_yaml, save_map_yaml
from sim.worldgen import generated_world


def box_room(size: float, res: float, origin: tuple[float, float] = (0.0, 0.0)) -> World:
    n = round(size / res)
    grid = np.zeros((n, n), dtype=bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    return World("box", grid, res, origin)


# --- the laser ---------------------------------------------------------------------------------


def test_open_space_beyond_range_scans_as_no_return() -> None:
    """A hall whose middle is farther than range_max from every wall used to crash ``cast``."""
    hall = box_room(20.0, 0.05)
    laser = Laser(hall)
    r = laser.cast(10.0, 10.0, 0.3)
    assert r.shape == (360,) and np.isinf(r).all()
    scan = laser.scan(10.0, 10.0, 0.3, np.random.default_rng(0))
    assert (scan == 0.0).all()
    # and near a wall it sees the wall as ever
    assert laser.cast(1.0, 10.0, math.pi)[0] == pytest.approx(0.95)


def test_generated_hall_drives_without_error() -> None:
    world = generated_world("gen:hall:easy:1")
    assert world.size == (20.0, 16.0)
    ep = Simulator(world, seed=3).run(_Straight(), 20.0)
    assert len(ep.trajectory) == 100


class _Straight:
    name = "straight"

    def reset(self) -> None:
        pass

    def decide(self, ranges, geometry) -> Command:  # type: ignore[no-untyped-def]
        return Command("forward", 0.15, 0.0)


@pytest.mark.parametrize("res", [0.03, 0.1])
def test_map_server_maps_at_other_resolutions_are_exact_to_their_cells(
    tmp_path: Path, res: float
) -> None:
    n = round(6.0 / res)
    grid = np.zeros((n, n), dtype=bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    grid[n // 2 : n // 2 + 3, n // 2 : n // 2 + 4] = True  # a block
    ox, oy = -2.3, 1.7
    save_map_yaml(World("m", grid, res, (ox, oy)), tmp_path / "m.yaml")
    world = load_map_yaml(tmp_path / "m.yaml")
    np.testing.assert_array_equal(world.occupied, grid)
    assert world.resolution == res and world.origin == (ox, oy)
    lo, hi = ox + res, ox + (n - 1) * res  # the free inside, on both axes (shifted by oy on y)
    laser = Laser(world, LaserConfig(range_max=20.0))
    x, y = ox + 1.0, oy + 1.0
    r = laser.cast(x, y, 0.0)
    assert r[0] == pytest.approx(hi - x, abs=1e-9)  # east wall
    assert r[180] == pytest.approx(x - lo, abs=1e-9)  # west wall
    assert r[270] == pytest.approx(y - (oy + res), abs=1e-9)  # south wall
    # towards the block's lower-left corner cell from below-left: the block's bottom face
    bx, by = ox + (n // 2) * res, oy + (n // 2) * res
    r = laser.cast(bx + 0.5 * res, by - 1.0, math.pi / 2)
    assert r[0] == pytest.approx(1.0, abs=1e-9)
    # collisions: a footprint touching the west wall's inner face, by 1 µm either side
    assert world.collides(lo + 0.105 - 1e-6, oy + 2.5, 0.105)
    assert not world.collides(lo + 0.105 + 1e-6, oy + 2.5, 0.105)
    assert world.collides(bx - 0.105 + 1e-6, by + res, 0.105)
    assert not world.collides(bx - 0.105 - 1e-6, by + res, 0.105)


# --- coverage ----------------------------------------------------------------------------------


def test_coverage_of_a_robot_standing_still_is_one_disc() -> None:
    world = box_room(6.0, 0.05)
    reach = reachable_cells(world, 0.105, 0.35)
    assert reach.sum() == (~world.occupied).sum()  # every free cell of an empty room
    # a point at a cell centre: exactly the cells whose centres lie within 0.5 m
    c = coverage(world, [[3.025, 3.025]] * 50, minutes=1.0)
    assert c["covered_m2"] == pytest.approx(disc_cells_area(0.05))
    assert c["covered_m2"] == pytest.approx(math.pi * COVER_RADIUS**2, rel=0.02)
    assert c["reachable_m2"] == pytest.approx(5.9**2)  # every free cell: 118 × 118 of 5 cm
    assert c["coverage_pct"] == pytest.approx(100 * c["covered_m2"] / 5.9**2)
    assert c["new_area_m2_per_min"] == pytest.approx(c["covered_m2"])


def test_coverage_of_a_circle_is_its_annulus_and_does_not_grow_with_laps() -> None:
    world = box_room(6.0, 0.05)
    t = np.linspace(0, 2 * math.pi, 400, endpoint=False)
    lap = np.column_stack([3.0 + 1.0 * np.cos(t), 3.0 + 1.0 * np.sin(t)])
    one = coverage(world, lap, minutes=1.0)
    ten = coverage(world, np.tile(lap, (10, 1)), minutes=10.0)
    # radius 1 m ± 0.5 m: the annulus of π (1.5² − 0.5²) = 2π m², to the cells
    assert one["covered_m2"] == pytest.approx(2 * math.pi, rel=0.02)
    assert ten["covered_m2"] == one["covered_m2"]
    assert ten["new_area_m2_per_min"] == pytest.approx(one["new_area_m2_per_min"] / 10)


def test_coverage_of_a_sweep_is_the_whole_room() -> None:
    world = box_room(6.0, 0.05)
    rows = []
    # lanes 0.75 m apart from 0.35 to 5.6 m: no free cell centre is more than 0.5 m from one
    for k, y in enumerate([*np.arange(0.35, 5.5, 0.75), 5.6]):
        xs = np.arange(0.35, 5.66, 0.04)
        rows.append(np.column_stack([xs if k % 2 == 0 else xs[::-1], np.full_like(xs, y)]))
    c = coverage(world, np.concatenate(rows))
    assert c["coverage_pct"] == pytest.approx(100.0)


def test_reachable_area_leaves_out_what_the_robot_cannot_get_near() -> None:
    world = box_room(6.0, 0.05)
    grid = world.occupied.copy()
    grid[:, 60] = True  # a wall across the room at x = 3.0–3.05 …
    grid[55:59, 60] = False  # … with a 0.2 m slit: narrower than the 0.21 m robot
    split = World("split", grid, 0.05)
    reach = reachable_cells(split, 0.105, 0.35)
    # both halves hold start poses, so both count; the slit's own cells are near both sides
    assert reach[:, :60].sum() > 0 and reach[:, 61:].sum() > 0
    sealed = grid.copy()
    sealed[1:-1, 61:-1] = True  # fill the right half but for a pocket 0.15 m wide, 0.75 m
    sealed[50:70, 75:78] = False  # beyond the wall: too narrow for the robot, too far to count
    world2 = World("pocket", sealed, 0.05)
    reach2 = reachable_cells(world2, 0.105, 0.35)
    # the pocket is too narrow for the robot's centre and more than 0.5 m from where it can go
    assert not reach2[:, 75:78].any()
    assert reach2[:, 59].any()  # while the face of the wall counts


# --- walkers -----------------------------------------------------------------------------------


def test_walker_walks_its_path_forth_and_back_at_its_speed() -> None:
    w = Walker(((0.0, 0.0), (3.0, 0.0), (3.0, 4.0)), speed=1.0)
    assert w.length == pytest.approx(7.0)
    assert w.position(0.0) == pytest.approx((0.0, 0.0))
    assert w.position(2.0) == pytest.approx((2.0, 0.0))
    assert w.position(5.0) == pytest.approx((3.0, 2.0))
    assert w.position(7.0) == pytest.approx((3.0, 4.0))
    assert w.position(9.0) == pytest.approx((3.0, 2.0))  # on its way back
    assert w.position(14.0) == pytest.approx((0.0, 0.0))
    assert w.position(16.0) == pytest.approx((2.0, 0.0))


def test_random_walkers_stay_clear_of_the_map_and_are_seeded() -> None:
    world = generated_world("gen:clutter:medium:2")
    a = random_walkers(world, 3, seed=7)
    b = random_walkers(world, 3, seed=7)
    assert [w.waypoints for w in a.walkers] == [w.waypoints for w in b.walkers]
    for w in a.walkers:
        assert 0.3 <= w.speed <= 1.2
        for t in np.arange(0.0, 60.0, 0.5):
            x, y = w.position(float(t))
            assert world.clearance(x, y, horizon=1.0) >= w.radius


def test_the_laser_sees_walkers() -> None:
    world = box_room(6.0, 0.05)
    laser = Laser(world)
    r = laser.cast(1.0, 3.0, 0.0, discs=[[2.5, 3.0, 0.25]])
    assert r[0] == pytest.approx(1.25)  # 1.5 m to the centre less the radius
    assert r[180] == pytest.approx(0.95)  # the wall behind is unchanged
    assert r[90] == pytest.approx(2.95)
    # beam 9° to the left passes 0.235 m from its centre: the exact chord entry
    a = math.radians(9)
    b = 1.5 * math.cos(a)
    want = b - math.sqrt(0.25**2 - (1.5 * math.sin(a)) ** 2)
    assert r[9] == pytest.approx(want)
    assert np.isinf(r[10])  # 0.26 m off: a miss, and the east wall is out of range


class _Still:
    name = "still"

    def reset(self) -> None:
        pass

    def decide(self, ranges, geometry) -> Command:  # type: ignore[no-untyped-def]
        return Command("stop", 0.0, 0.0)


def _sim_with(walker: Walker, pose: tuple[float, float, float], seed: int = 0) -> Simulator:
    sim = Simulator(box_room(8.0, 0.05), seed=seed, walkers=Walkers([walker]))
    sim.pose.x, sim.pose.y, sim.pose.yaw = pose
    return sim


def test_a_walker_running_into_a_standing_robot_is_not_the_robots_collision() -> None:
    walker = Walker(((1.0, 4.0), (7.0, 4.0)), speed=1.0, radius=0.25)
    sim = _sim_with(walker, (4.0, 4.0, math.pi / 2))
    ep = sim.run(_Still(), 4.0)
    kinds = [e.kind for e in ep.events]
    assert kinds and kinds[0] == WALKER_HIT
    t_hit = ep.events[0].t  # the walker's front reaches the footprint: 3.0 − 0.355 = 2.645 m
    assert t_hit == pytest.approx(3.0 - 0.355, abs=0.021)
    assert ep.interventions == 0 and ep.walker_hits >= 1
    assert ep.score()["walker_hits"] == ep.walker_hits


def test_driving_into_a_walker_is_the_robots_collision() -> None:
    walker = Walker(((6.0, 4.0), (6.0, 4.0 + 1e-9)), speed=0.0, radius=0.25)  # standing there
    sim = _sim_with(walker, (4.0, 4.0, 0.0))
    ep = sim.run(_Straight(), 20.0)
    assert ep.events[0].kind == COLLISION
    # it drives 2.0 − 0.355 m at 0.15 m/s before the discs touch
    assert ep.events[0].t == pytest.approx((2.0 - 0.355) / 0.15, abs=0.021)
    assert ep.interventions >= 1 and ep.collisions >= 1
    # counted apart from the walls: the first collision is the walker's, and the score says so
    assert ep.events[0].walker and 1 <= ep.walker_collisions <= ep.collisions
    assert ep.score()["walker_collisions"] == ep.walker_collisions
    walls = sum(e.kind == COLLISION and not e.walker for e in ep.events)
    assert walls == ep.collisions - ep.walker_collisions


# --- the explorer ------------------------------------------------------------------------------


def test_explorer_remembers_where_it_has_been() -> None:
    """Its memory is its own state: odometry from its own commands, a map drawn from its scans,
    the places it has passed; a scan alone does not show it, and reset() forgets it."""
    from sim.explorer import ExplorerDriver

    world = box_room(6.0, 0.05)
    sim = Simulator(world, seed=2)
    sim.pose.x, sim.pose.y, sim.pose.yaw = 3.0, 3.0, 0.0
    d = ExplorerDriver(seed=1)
    ep = sim.run(d, 30.0)
    assert ep.interventions == 0
    # odometry: where it thinks it is at the last scan is where it was, in the frame it
    # started in (at 3, 3 facing +x)
    last = ep.trajectory[-1]
    assert (d.x, d.y) == pytest.approx((last[1] - 3.0, last[2] - 3.0), abs=1e-6)
    assert d.yaw == pytest.approx(last[3], abs=1e-6)
    # it has seen the room's walls and passed near a good part of its floor
    assert (d.occ_hits > 0).sum() > 100
    assert d.been.sum() * 0.01 > 2.0  # > 2 m² passed near
    d.reset()  # picked up: the memory goes with the old frame
    assert not d.been.any() and not d.occ_hits.any() and (d.x, d.y) == (0.0, 0.0)


def test_explorer_covers_more_than_the_baseline_in_a_house() -> None:
    from sim.driver import BaselineDriver
    from sim.explorer import ExplorerDriver
    from sim.world import get_world

    world = get_world("house")
    got = {}
    for driver in (ExplorerDriver(seed=3), BaselineDriver()):
        ep = Simulator(world, seed=3).run(driver, 300.0)
        got[driver.name] = coverage(world, ep.trajectory[:, 1:3])["coverage_pct"]
    assert got["explorer"] > got["baseline"] + 8


# --- statistics --------------------------------------------------------------------------------


def test_mean_ci_and_wilson_by_hand() -> None:
    ci = mean_ci([1.0, 2.0, 3.0, 4.0])
    # mean 2.5, s = 1.2910, t(0.975, 3) = 3.18245
    assert ci["mean"] == 2.5
    assert ci["hi"] - 2.5 == pytest.approx(3.182446 * 1.290994 / 2, rel=1e-5)
    w = wilson(8, 10)
    assert (w["lo"], w["hi"]) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    assert wilson(10, 10)["hi"] == pytest.approx(1.0)
    r = pooled_ratio_ci([1, 0, 2], [100.0, 200.0, 300.0], scale=1000.0)
    assert r["mean"] == pytest.approx(5.0) and r["lo"] <= 5.0 <= r["hi"]
    assert pooled_ratio_ci([5.0, 6.0], [0, 0])["mean"] is None


def test_paired_comparison_finds_the_known_answer() -> None:
    rng = np.random.default_rng(0)
    base = rng.uniform(20, 60, size=30)  # per-start difficulty, shared by both drivers
    better = base + 5.0 + rng.normal(0, 1.0, size=30)  # 5 points more on every start
    res = paired(better, base, higher_is_better=True)
    assert res["better"] == "a"
    assert res["lo"] < 5.0 < res["hi"] and res["lo"] > 3.5
    assert res["p_wilcoxon"] < 1e-5
    # for a lower-is-better metric the same numbers make b the better one
    assert paired(better, base, higher_is_better=False)["better"] == "b"
    # pure noise around the same values: no verdict
    same = base + rng.normal(0, 1.0, size=30)
    assert paired(same - same.mean() + base.mean(), base, True)["better"] == "tie"
    # identical drivers
    tie = paired(base, base, True)
    assert tie["better"] == "tie" and tie["p_wilcoxon"] == 1.0 and tie["mean_diff"] == 0.0
    # unpaired starts would hide it: the spread between starts is far larger than 5
    assert float(np.std(base)) > 5


def test_the_explorer_records_joy_like_the_first_teacher(tmp_path: Path) -> None:
    from aisra.labels import CLASS_NAMES
    from sim.record import label_counts, record
    from sim.world import get_world

    episode, recorder = record(
        get_world("house"), tmp_path / "e.bag", minutes=0.3, seed=2, teacher="explorer"
    )
    assert episode.driver == "explorer"
    counts = label_counts(recorder)
    assert sum(counts.values()) == recorder.counts["joy"] == recorder.counts["scan"] == 90
    assert set(counts) <= set(CLASS_NAMES) and counts.get("forward", 0) > 0
    with pytest.raises(Exception, match="unknown teacher"):
        record(get_world("house"), tmp_path / "x.bag", minutes=0.1, seed=2, teacher="nobody")
