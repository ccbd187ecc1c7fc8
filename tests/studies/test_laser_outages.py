"""studies.laser_outages: the laser cut in the closed loop, the watchdog against riding through."""

from __future__ import annotations

import numpy as np
import pytest

from aisra.forward import RigidForward
from sim.driver import Command
from sim.engine import COLLISION, STUCK, Event
from studies.laser_outages import (
    DropoutDriver,
    DropoutSchedule,
    collision_rise,
    compare,
    goal,
    per_dropout,
)


class Constant:
    name = "constant"

    def reset(self) -> None:
        pass

    def decide(self, ranges, geometry) -> Command:  # type: ignore[no-untyped-def]
        return Command("forward", 0.2, 0.0)


def test_schedule_is_seeded_and_within_bounds() -> None:
    a = DropoutSchedule(6.0, 0.2, 3.0, seed=1).intervals(600.0)
    assert a == DropoutSchedule(6.0, 0.2, 3.0, seed=1).intervals(600.0)
    assert 30 < len(a) < 100
    assert all(0.2 <= e - s <= 3.0 for s, e in a)
    assert all(a[i][1] <= a[i + 1][0] for i in range(len(a) - 1))


def test_watchdog_holds_then_stops_and_ride_is_bounded() -> None:
    scan = np.full(360, 2.0, dtype=np.float32)
    cut = [(1.0, 4.0)]  # scans at 0.2 s steps; 1.0 … 3.8 are missing
    wd = DropoutDriver(Constant(), cut, 0.2, "watchdog")
    got = [wd.decide(scan, None).linear for _ in range(25)]  # type: ignore[arg-type]
    # scan i at t = 0.2 i: 1.0 and 1.2 hold the last command (< 0.5 s since 0.8), then zero
    assert got[5:7] == [0.2, 0.2] and all(v == 0.0 for v in got[7:20]) and got[20] == 0.2
    ride = DropoutDriver(Constant(), cut, 0.2, "ride", RigidForward(360, 0.2, 3.5), horizon=1.0)
    got = [ride.decide(scan, None).linear for _ in range(25)]  # type: ignore[arg-type]
    blind = got[5:20]
    assert blind[:5] == [0.1] * 5 and all(v == 0.0 for v in blind[5:])  # 1 s at half speed
    assert ride.ride_steps == 5


def test_ride_through_costs_less_stopped_time_than_the_watchdog() -> None:
    sched = DropoutSchedule(8.0, 0.3, 1.0)
    rows = compare(["house"], [0], 90.0, sched, {
        "watchdog": lambda: ("watchdog", None, 0.0),
        "ride": lambda: ("ride", RigidForward(360, 0.2, 3.5), 1.0),
    })  # fmt: skip
    wd, ride = rows
    assert wd["dropouts"] > 5
    assert ride["ride_steps"] > 0
    assert ride["time_stopped_s"] < wd["time_stopped_s"]


def test_stopped_time_is_counted_per_dropout_the_same_way_for_both_modes() -> None:
    scan = np.full(360, 2.0, dtype=np.float32)
    cut = [(1.0, 4.0), (4.6, 4.9)]  # scans 1.0 … 3.8 missing, then 4.6 and 4.8
    wd = DropoutDriver(Constant(), cut, 0.2, "watchdog")
    ride = DropoutDriver(Constant(), cut, 0.2, "ride", RigidForward(360, 0.2, 3.5), horizon=1.0)
    for _ in range(30):
        wd.decide(scan, None)  # type: ignore[arg-type]
        ride.decide(scan, None)  # type: ignore[arg-type]
    # watchdog: 1.0 and 1.2 hold the last command, 1.4 … 3.8 stopped; the short one is held
    assert wd.stopped == pytest.approx([13 * 0.2, 0.0])
    # ride: 1.0 … 1.8 blind, 2.0 … 3.8 stopped; the short one driven blind
    assert ride.stopped == pytest.approx([10 * 0.2, 0.0])


def test_collisions_belong_to_the_dropout_they_follow() -> None:
    events = [Event(2.5, 0, 0, COLLISION), Event(4.4, 0, 0, COLLISION), Event(9.0, 0, 0, STUCK)]
    got = per_dropout([(1.0, 4.0), (8.0, 8.5)], [2.0, 0.4], events, 30.0, grace=0.5)
    assert [d["collisions"] for d in got] == [2, 0]
    assert [d["interventions"] for d in got] == [2, 1]
    assert [d["duration_s"] for d in got] == [3.0, 0.5]
    # counted once: the next dropout starts within the first's grace
    got = per_dropout([(1.0, 4.0), (4.2, 5.0)], [0.0, 0.0], events, 30.0, grace=0.5)
    assert [d["collisions"] for d in got] == [1, 1]
    assert per_dropout([], [], events, 30.0) == []  # a run without dropouts


def test_goal_splits_dropouts_by_the_horizon() -> None:
    sched = DropoutSchedule(10.0, 0.3, 2.5)
    rows = compare(["house"], [0], 90.0, sched, {
        "watchdog": lambda: ("watchdog", None, 0.0),
        "ride": lambda: ("ride", RigidForward(360, 0.2, 3.5), 1.0),
    })  # fmt: skip
    wd, ride = rows
    assert ride["dropouts_detail"][0]["duration_s"] == wd["dropouts_detail"][0]["duration_s"]
    durations = [d["duration_s"] for d in wd["dropouts_detail"]]
    assert any(d <= 1.0 for d in durations) and any(d > 1.0 for d in durations)
    (entry,) = goal(rows)
    short, long = entry["short"], entry["long"]
    assert int(short["dropouts"]) + int(long["dropouts"]) == wd["dropouts"]
    total = float(short["watchdog_stopped_s"]) + float(long["watchdog_stopped_s"])
    assert total == pytest.approx(wd["sensor_stopped_s"], abs=0.1)
    # a dropout within the horizon is driven through; the longer ones still stop
    assert float(short["ride_stopped_s"]) == 0.0 < float(long["ride_stopped_s"])
    assert float(long["ride_stopped_s"]) < float(long["watchdog_stopped_s"])
    assert entry["predictor"] == "forward_rigid" and entry["horizon_s"] == 1.0


def test_collision_rise_is_the_first_horizon_with_extra_collisions() -> None:
    def entry(pred: str, h: float, short: int, long: int) -> dict[str, object]:
        part = {"extra_collisions": short}, {"extra_collisions": long}
        return {"predictor": pred, "horizon_s": h, "short": part[0], "long": part[1]}

    table = [entry("copy", h, 0, int(h >= 2)) for h in (3.0, 1.0, 2.0)]
    table += [entry("rigid", h, 0, 0) for h in (1.0, 2.0)]
    assert collision_rise(table) == {"copy": 2.0, "rigid": None}  # type: ignore[arg-type]
