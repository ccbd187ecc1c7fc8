"""Whole-laser dropouts in the closed loop: the watchdog alone against riding through them.

:class:`DropoutSchedule` draws dropouts as a Poisson process (``rate_per_min``) with durations
uniform in ``[min_s, max_s]`` (default 0.2–3 s), seeded, in simulated time. :class:`DropoutDriver`
wraps a driver: while the laser is out it gets no scan, and

- ``mode="watchdog"`` (today's node): the last command holds until ``scan_timeout`` has passed
  since the last scan, then the robot stops until scans return;
- ``mode="ride"``: one scan period after the last scan it decides on the forward model's
  predicted scan (:mod:`aisra.forward`), with the stop zone on the predicted ranges and the
  command times ``speed_scale``, for at most ``horizon`` seconds, then stops as the watchdog.

:func:`compare` runs the same worlds, seeds and dropout schedule for each mode and predictor.
``python -m sim.dropouts`` prints the table (and writes JSON with ``--out``).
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

from aisra.control import DEFAULT_STOP_DISTANCE, DEFAULT_STOP_HALF_ANGLE
from aisra.forward import (
    CopyForward,
    ForwardModel,
    RigidForward,
    canonical_geometry,
    load_forward,
)
from aisra.scan import ScanGeometry, canonical_angles
from sim.driver import Command, ScriptedDriver
from sim.engine import Driver, SimConfig, Simulator
from sim.world import get_world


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
    """``inner`` with the laser cut during ``intervals`` (module docstring)."""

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
        self.blind_steps = 0
        self.dropout_scans = 0
        a = canonical_angles(360)
        self._front = np.abs(np.mod(a + math.pi, 2 * math.pi) - math.pi) <= DEFAULT_STOP_HALF_ANGLE
        self.geometry = canonical_geometry(360, range_max)

    def reset(self) -> None:  # an intervention: the robot is put down elsewhere
        self.inner.reset()
        if self.model is not None:
            self.model.reset()
        self.next = None
        self.last_real = -math.inf

    def _out(self, t: float) -> bool:
        return any(a <= t < b for a, b in self.intervals)

    def decide(self, ranges: npt.NDArray[np.float32], geometry: ScanGeometry) -> Command:
        self.t = round(self.t + self.period, 9)
        t = self.t
        if not self._out(t):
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
                if lin > 0 and float(pred[self._front].min()) < DEFAULT_STOP_DISTANCE:
                    lin = 0.0
                lin, ang = lin * self.speed_scale, ang * self.speed_scale
                self.next = self.model.step(pred, lin, ang) if self.model else None
                self.blind_steps += 1
                self.last_cmd = replace(cmd, linear=lin, angular=ang)
                return self.last_cmd
            return Command("stop", 0.0, 0.0)
        if since < self.scan_timeout:  # the base holds the last command until the watchdog
            return self.last_cmd
        return Command("stop", 0.0, 0.0)


def compare(
    worlds: Sequence[str],
    seeds: Sequence[int],
    seconds: float,
    schedule: DropoutSchedule,
    variants: dict[str, Callable[[], tuple[str, ForwardModel | None, float]]],
) -> list[dict[str, Any]]:
    """One score row per world, seed and variant (``variants``: name → (mode, model, horizon))."""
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
                    "dropout_s": round(out_s, 2), "blind_steps": drv.blind_steps,
                })  # fmt: skip
    return rows


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    by: dict[str, dict[str, float]] = {}
    for r in rows:
        s = by.setdefault(r["variant"], {"runs": 0})
        s["runs"] += 1
        for k in ("collisions", "interventions", "time_stopped_s", "distance_m", "blind_steps"):
            s[k] = s.get(k, 0.0) + r[k]
    return [{"variant": k} | {a: round(b, 2) for a, b in v.items()} for k, v in by.items()]


def _ride(
    make: Callable[[], ForwardModel], horizon: float
) -> tuple[str, ForwardModel | None, float]:
    return "ride", make(), horizon


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim.dropouts", description=__doc__)
    p.add_argument("--world", action="append")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--seconds", type=float, default=300.0)
    p.add_argument("--rate", type=float, default=4.0, help="dropouts per minute")
    p.add_argument("--min-s", type=float, default=0.2)
    p.add_argument("--max-s", type=float, default=3.0)
    p.add_argument("--horizon", type=float, action="append", help="blind horizon(s), s")
    p.add_argument("--forward-model-dir", type=Path, help="a forward_esn directory too")
    p.add_argument("--out", type=Path)
    a = p.parse_args(argv)
    schedule = DropoutSchedule(a.rate, a.min_s, a.max_s)
    variants: dict[str, Callable[[], tuple[str, ForwardModel | None, float]]] = {
        "no dropouts": lambda: ("none", None, 0.0),
        "watchdog": lambda: ("watchdog", None, 0.0),
    }
    makers: dict[str, Callable[[], ForwardModel]] = {"copy": CopyForward, "rigid": RigidForward}
    if a.forward_model_dir:
        makers["esn"] = partial(load_forward, a.forward_model_dir)
    for h in a.horizon or [1.0]:
        for name, make in makers.items():
            variants[f"ride {name} h{h:g}"] = partial(_ride, make, float(h))
    rows = compare(a.world or ["house"], range(a.seeds), a.seconds, schedule, variants)
    summary = summarise(rows)
    for s in summary:
        print(json.dumps(s))
    if a.out:
        a.out.write_text(json.dumps({"rows": rows, "summary": summary}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
