"""Laser outages (whole-laser dropouts) in the closed loop: the watchdog alone against riding
through them. (Single beams' invalid returns are :mod:`sim.beam_dropouts`.)

:class:`DropoutSchedule` draws dropouts as a Poisson process (``rate_per_min``) with durations
uniform in ``[min_s, max_s]`` (default 0.2–3 s), seeded, in simulated time. :class:`DropoutDriver`
wraps a driver: while the laser is out it gets no scan, and

- ``mode="watchdog"`` (today's node): the last command holds until ``scan_timeout`` has passed
  since the last scan, then the robot stops until scans return;
- ``mode="ride"``: one scan period after the last scan it decides on the forward model's
  predicted scan (:mod:`aisra.forward`; the learned and copy predictors are
  :mod:`studies.forward_model`), with the stop zone on the predicted ranges and the command times
  ``speed_scale``, for at most ``horizon`` seconds, then stops as the watchdog.

:func:`compare` runs the same worlds, seeds and dropout schedule for each mode and predictor and
accounts per dropout (:func:`per_dropout`: the time stopped in it, counted alike for every mode,
and the collisions up to ``grace`` s after it); :func:`goal` checks the issue's goal on the
dropouts up to the horizon and on the longer ones apart, against the watchdog on the same runs,
as ranges over seeds; :func:`collision_rise` names the first swept horizon that costs extra
collisions. ``python -m studies.laser_outages`` prints all three (and writes JSON with ``--out``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.forward import ForwardModel, RigidForward, canonical_geometry
from aisra.scan import ScanGeometry, canonical_angles
from aisra.settings import Settings
from sim.driver import Command, ScriptedDriver
from sim.engine import COLLISION, INTERVENTIONS, Driver, Event, SimConfig, Simulator
from sim.world import get_world
from studies.forward_model import CopyForward, load_forward


@dataclass(frozen=True)
class DropoutSchedule:
    """Dropout intervals ``[(start, end), …]`` in simulated seconds (see the module)."""

    rate_per_min: float = 4.0
    min_s: float = 0.2
    max_s: float = 3.0
    seed: int = 0

    def intervals(self, seconds: float) -> list[tuple[float, float]]:
        rng = np.random.default_rng(self.seed)
        out: list[tuple[float, float]] = []
        t = 0.0
        while self.rate_per_min > 0:
            t += float(rng.exponential(60.0 / self.rate_per_min))
            if t >= seconds:
                break
            d = float(rng.uniform(self.min_s, self.max_s))
            out.append((t, t + d))
            t += d
        return out


class DropoutDriver:
    """``inner`` with the laser cut during ``intervals`` (module docstring).

    ``stopped[i]``: seconds of dropout ``i`` in which the command sent was zero (both
    velocities), counted per scan period the same way for every mode: the time the robot stands
    because the sensor is out (the watchdog's stop, the horizon's stop, or a stop decided on a
    predicted scan).
    """

    def __init__(
        self,
        inner: Driver,
        intervals: list[tuple[float, float]],
        period: float,
        mode: str = "watchdog",
        model: ForwardModel | None = None,
        horizon: float = 1.0,
        speed_scale: float = 0.5,
        scan_timeout: float = 0.5,
        range_max: float = 3.5,
        label: str = "",
    ) -> None:
        self.inner = inner
        self.name = label or f"{inner.name}+{mode}"
        self.intervals = intervals
        self.period = period
        self.mode = mode
        self.model = model
        self.horizon = horizon
        self.speed_scale = speed_scale
        self.scan_timeout = scan_timeout
        self.range_max = range_max
        self.t = -period  # the engine asks once per scan period
        self.last_real = -math.inf
        self.last_cmd = Command("stop", 0.0, 0.0)
        self.next: npt.NDArray[np.float32] | None = None
        self.ride_steps = 0
        self.dropout_scans = 0
        self.stopped = [0.0] * len(intervals)
        a = canonical_angles(360)
        stop = Settings()  # the stop zone on predicted ranges: the node's default one
        self.stop_distance = stop.stop_distance
        self._front = np.abs(np.mod(a + math.pi, 2 * math.pi) - math.pi) <= stop.stop_half_angle
        self.geometry = canonical_geometry(360, range_max)

    def reset(self) -> None:  # an intervention: the robot is put down elsewhere
        self.inner.reset()
        if self.model is not None:
            self.model.reset()
        self.next = None
        self.last_real = -math.inf

    def _which(self, t: float) -> int:
        """The index of the dropout under way at ``t``, or -1."""
        return next((i for i, (a, b) in enumerate(self.intervals) if a <= t < b), -1)

    def decide(self, ranges: npt.NDArray[np.float32], geometry: ScanGeometry) -> Command:
        self.t = round(self.t + self.period, 9)
        k = self._which(self.t)
        cmd = self._decide(ranges, geometry, self.t, k >= 0)
        if k >= 0 and cmd.linear == 0.0 and cmd.angular == 0.0:
            self.stopped[k] += self.period
        return cmd

    def _decide(
        self, ranges: npt.NDArray[np.float32], geometry: ScanGeometry, t: float, out: bool
    ) -> Command:
        if not out:
            cmd = self.inner.decide(ranges, geometry)
            self.last_real, self.last_cmd = t, cmd
            if self.model is not None:
                r = np.asarray(ranges, dtype=np.float32)
                r = np.where((r > 0) & (r <= self.range_max), r, self.range_max)
                self.next = self.model.step(r, cmd.linear, cmd.angular)
            return cmd
        self.dropout_scans += 1
        since = t - self.last_real
        if self.mode == "ride" and self.next is not None:
            used = since - self.period  # blind time before this step
            if used + self.period <= self.horizon + 1e-9:
                pred = self.next
                cmd = self.inner.decide(pred, self.geometry)
                lin, ang = cmd.linear, cmd.angular
                if lin > 0 and float(pred[self._front].min()) < self.stop_distance:
                    lin = 0.0
                lin, ang = lin * self.speed_scale, ang * self.speed_scale
                self.next = self.model.step(pred, lin, ang) if self.model else None
                self.ride_steps += 1
                self.last_cmd = replace(cmd, linear=lin, angular=ang)
                return self.last_cmd
            return Command("stop", 0.0, 0.0)
        if since < self.scan_timeout:  # the base holds the last command until the watchdog
            return self.last_cmd
        return Command("stop", 0.0, 0.0)


GRACE_S = 1.0  # s after a dropout ends in which a collision still counts as its


def per_dropout(
    intervals: list[tuple[float, float]],
    stopped: Sequence[float],
    events: Sequence[Event],
    seconds: float,
    grace: float = GRACE_S,
) -> list[dict[str, float]]:
    """Per dropout: its duration (s, within the run), the time stopped in it, and the collisions
    and interventions from its start to ``grace`` s after its end (or to the next one's start)."""
    out = []
    starts = [a for a, _ in intervals[1:]] + [math.inf] * bool(intervals)
    for (a, b), st, nxt in zip(intervals, stopped, starts, strict=True):
        hit = [e for e in events if a <= e.t <= b + grace and e.t < nxt]
        out.append({
            "duration_s": round(min(b, seconds) - a, 3), "stopped_s": round(st, 3),
            "collisions": sum(e.kind == COLLISION for e in hit),
            "interventions": sum(e.kind in INTERVENTIONS for e in hit),
        })  # fmt: skip
    return out


def compare(
    worlds: Sequence[str],
    seeds: Sequence[int],
    seconds: float,
    schedule: DropoutSchedule,
    variants: dict[str, Callable[[], tuple[str, ForwardModel | None, float]]],
    grace: float = GRACE_S,
) -> list[dict[str, Any]]:
    """One score row per world, seed and variant (``variants``: name → (mode, model, horizon)),
    with the per-dropout accounting (:func:`per_dropout`) under ``dropouts_detail``."""
    rows = []
    cfg = SimConfig()
    for world in worlds:
        for seed in seeds:
            intervals = replace(schedule, seed=schedule.seed + seed).intervals(seconds)
            out_s = sum(min(b, seconds) - a for a, b in intervals)
            for name, make in variants.items():
                mode, model, horizon = make()
                sim = Simulator(get_world(world), cfg, seed=seed)
                drv = DropoutDriver(
                    ScriptedDriver(seed=seed),
                    intervals if mode != "none" else [],
                    cfg.laser.period,
                    "ride" if mode == "ride" else "watchdog",
                    model,
                    horizon,
                    label=name,
                )
                ep = sim.run(drv, seconds)
                s = ep.score()
                rows.append({
                    "world": world, "seed": seed, "variant": name, "collisions": s["collisions"],
                    "interventions": s["interventions"], "time_stopped_s": s["time_stopped_s"],
                    "distance_m": s["distance_m"], "dropouts": len(intervals),
                    "dropout_s": round(out_s, 2), "ride_steps": drv.ride_steps,
                    "mode": mode, "predictor": getattr(model, "kind", None),
                    "horizon_s": horizon, "sensor_stopped_s": round(sum(drv.stopped), 2),
                    "dropouts_detail": per_dropout(
                        drv.intervals, drv.stopped, ep.events, seconds, grace
                    ),
                })  # fmt: skip
    return rows


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    by: dict[str, dict[str, float]] = {}
    for r in rows:
        s = by.setdefault(r["variant"], {"runs": 0})
        s["runs"] += 1
        keys = ("collisions", "interventions", "time_stopped_s", "sensor_stopped_s", "distance_m")
        for k in (*keys, "ride_steps"):
            s[k] = s.get(k, 0.0) + r[k]
    return [{"variant": k} | {a: round(b, 2) for a, b in v.items()} for k, v in by.items()]


def _span(values: Sequence[float], digits: int = 2) -> str:
    """``min–max`` (one value when they agree; ``n/a`` for none)."""
    if not values or any(math.isnan(v) for v in values):
        return "n/a"
    lo, hi = round(min(values), digits), round(max(values), digits)
    return f"{lo:g}" if lo == hi else f"{lo:g}–{hi:g}"


def goal(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The issue's goal checked on the dropouts it is about: for each ride-through variant
    against the watchdog on the same runs, split by dropout duration (``≤`` the horizon and
    ``>`` it): the time stopped because of the sensor, the share of the watchdog's stopped time
    saved, and the collisions (all per seed, summed over worlds, then as ranges over seeds)."""
    watchdog = {(r["world"], r["seed"]): r for r in rows if r["mode"] == "watchdog"}
    seeds = sorted({r["seed"] for r in watchdog.values()})
    out = []
    for name in dict.fromkeys(r["variant"] for r in rows if r["mode"] == "ride"):
        ride = [r for r in rows if r["variant"] == name]
        h = float(ride[0]["horizon_s"])
        entry: dict[str, Any] = {
            "variant": name, "predictor": ride[0]["predictor"], "horizon_s": h,
        }  # fmt: skip
        for part, short in (("short", True), ("long", False)):
            per: dict[str, list[float]] = {k: [] for k in ("n", "wd_s", "ride_s", "wd_c", "ride_c")}
            for seed in seeds:
                tot = dict.fromkeys(per, 0.0)
                for r in (r for r in ride if r["seed"] == seed):
                    w = watchdog[(r["world"], seed)]
                    for dw, dr in zip(w["dropouts_detail"], r["dropouts_detail"], strict=True):
                        if (dw["duration_s"] <= h + 1e-9) == short:
                            tot["n"] += 1
                            tot["wd_s"] += dw["stopped_s"]
                            tot["ride_s"] += dr["stopped_s"]
                            tot["wd_c"] += dw["collisions"]
                            tot["ride_c"] += dr["collisions"]
                for k in per:
                    per[k].append(tot[k])
            pairs = zip(per["wd_s"], per["ride_s"], strict=True)
            saved = [1 - r / w if w > 0 else math.nan for w, r in pairs]
            entry[part] = {
                "dropouts": _span(per["n"], 0),
                "watchdog_stopped_s": _span(per["wd_s"], 1),
                "ride_stopped_s": _span(per["ride_s"], 1),
                "saved_share": _span([x for x in saved if not math.isnan(x)]),
                "watchdog_collisions": _span(per["wd_c"], 0),
                "ride_collisions": _span(per["ride_c"], 0),
                "extra_collisions": sum(per["ride_c"]) - sum(per["wd_c"]),
            }
        out.append(entry)
    return out


def collision_rise(table: list[dict[str, Any]]) -> dict[str, float | None]:
    """Per predictor: the smallest swept horizon at which its dropouts (short and long) cost more
    collisions than the watchdog's on the same runs; None when no swept horizon does."""
    rise: dict[str, float | None] = {}
    for e in sorted(table, key=lambda e: e["horizon_s"]):
        extra = e["short"]["extra_collisions"] + e["long"]["extra_collisions"]
        name = str(e["predictor"])
        if name not in rise:
            rise[name] = None
        if rise[name] is None and extra > 0:
            rise[name] = e["horizon_s"]
    return rise


def _ride(
    make: Callable[[], ForwardModel], horizon: float
) -> tuple[str, ForwardModel | None, float]:
    return "ride", make(), horizon


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m studies.laser_outages", description=__doc__)
    p.add_argument("--world", action="append")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--seconds", type=float, default=300.0)
    p.add_argument("--rate", type=float, default=4.0, help="dropouts per minute")
    p.add_argument("--min-s", type=float, default=0.2)
    p.add_argument("--max-s", type=float, default=3.0)
    p.add_argument("--horizon", type=float, action="append", help="ride-through horizon(s), s")
    p.add_argument(
        "--forward-model-dir",
        type=Path,
        action="append",
        default=[],
        help="a forward model directory too (repeatable; named after the directory)",
    )
    p.add_argument("--grace", type=float, default=GRACE_S, help="s after a dropout, collisions")
    p.add_argument("--out", type=Path)
    a = p.parse_args(argv)
    schedule = DropoutSchedule(a.rate, a.min_s, a.max_s)
    variants: dict[str, Callable[[], tuple[str, ForwardModel | None, float]]] = {
        "no dropouts": lambda: ("none", None, 0.0),
        "watchdog": lambda: ("watchdog", None, 0.0),
    }
    laser = SimConfig().laser  # the simulated laser's beams, period and range
    baseline = (laser.beams, laser.period, laser.range_max)
    makers: dict[str, Callable[[], ForwardModel]] = {
        "copy": partial(CopyForward, *baseline),
        "rigid": partial(RigidForward, *baseline),
    }
    for d in a.forward_model_dir:
        makers[d.name] = partial(load_forward, d)
    label: dict[str, str] = {}
    for h in a.horizon or [1.0]:
        for name, make in makers.items():
            variants[f"ride {name} h{h:g}"] = partial(_ride, make, float(h))
            label[f"ride {name} h{h:g}"] = name
    rows = compare(a.world or ["house"], range(a.seeds), a.seconds, schedule, variants, a.grace)
    for r in rows:
        r["predictor"] = label.get(r["variant"], r["predictor"])
    summary = summarise(rows)
    table = goal(rows)
    rise = collision_rise(table)
    for s in summary:
        print(json.dumps(s))
    for e in table:
        print(json.dumps(e, ensure_ascii=False))
    print(json.dumps({"collision_rate_rises_at_horizon_s": rise}))
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        doc = {"rows": rows, "summary": summary, "goal": table, "collision_rise": rise}
        a.out.write_text(json.dumps(doc, indent=1, ensure_ascii=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
