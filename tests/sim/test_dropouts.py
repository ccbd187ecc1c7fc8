"""sim.dropouts: the laser cut in the closed loop, the watchdog against riding through."""

from __future__ import annotations

import numpy as np

from aisra.forward import RigidForward
from sim.driver import Command
from sim.dropouts import DropoutDriver, DropoutSchedule, compare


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
    ride = DropoutDriver(Constant(), cut, 0.2, "ride", RigidForward(), horizon=1.0)
    got = [ride.decide(scan, None).linear for _ in range(25)]  # type: ignore[arg-type]
    blind = got[5:20]
    assert blind[:5] == [0.1] * 5 and all(v == 0.0 for v in blind[5:])  # 1 s at half speed
    assert ride.blind_steps == 5


def test_ride_through_costs_less_stopped_time_than_the_watchdog() -> None:
    sched = DropoutSchedule(8.0, 0.3, 1.0)
    rows = compare(["house"], [0], 90.0, sched, {
        "watchdog": lambda: ("watchdog", None, 0.0),
        "ride": lambda: ("ride", RigidForward(), 1.0),
    })  # fmt: skip
    wd, ride = rows
    assert wd["dropouts"] > 5
    assert ride["blind_steps"] > 0
    assert ride["time_stopped_s"] < wd["time_stopped_s"]
