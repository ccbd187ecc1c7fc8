"""``aisra-sim suite``: many worlds of graded difficulty, several runs each, every driver on the
same starts, and a verdict.

In the style of the BARN navigation challenge, adapted to a goal-free obstacle-avoidance driver:
a suite is a list of worlds (built-ins, generated ``gen:KIND:LEVEL:SEED`` worlds, map_server
maps), each with a difficulty level and a number of walkers; every driver drives every world
``runs`` times, run *k* of world *i* from the same start pose with the same sensor noise for all
drivers (simulator seed ``seed + 100·i + k``). Each episode is one joblib task: on this machine's
cores (``jobs``) or, with a Dask ``scheduler``, on a cluster through the same code path
(:func:`training.parallel.fit_backend`, as ``aisra-train grid``). An episode depends on its
world, seed and driver alone, so the numbers do not depend on where it ran.

The suite file (YAML)::

    name: my-suite
    runs: 3            # per world and driver
    minutes: 5         # simulated, per run
    seed: 1000
    worlds:
      - corridor
      - world: gen:rooms:hard:4
        walkers: 2
      - world: maps/office.yaml   # relative to the suite file
        level: hard
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from aisra.errors import AisraError
from aisra.settings import Settings
from sim.engine import SimConfig
from sim.world import World

LEVELS = ("easy", "medium", "hard")
REFERENCE_DRIVERS = ("scripted", "explorer", "baseline")
DRIVER_KINDS = ("model", *REFERENCE_DRIVERS)
DEFAULT_RUNS = 3
DEFAULT_MINUTES = 5.0
DEFAULT_SEED = 1000


@dataclass(frozen=True)
class SuiteWorld:
    spec: str  # what get_world takes (a map path is made absolute)
    level: str = "custom"
    walkers: int = 0

    @property
    def walker_seed(self) -> int:
        import zlib

        return zlib.crc32(self.spec.encode("utf-8"))


@dataclass(frozen=True)
class Suite:
    name: str
    worlds: tuple[SuiteWorld, ...]
    runs: int = DEFAULT_RUNS
    minutes: float = DEFAULT_MINUTES
    seed: int = DEFAULT_SEED


@dataclass(frozen=True)
class DriverSpec:
    name: str
    kind: str  # one of DRIVER_KINDS
    model: str | None = None  # the model directory, for kind "model"
    # kind "model": the controller's settings that differ from the defaults, as node parameters
    # (aisra.settings.Settings.changed(): plain values, so a task pickles for joblib and Dask)
    settings: Mapping[str, Any] = field(default_factory=dict, hash=False)
    params_file: str | None = None  # kind "model": the parameter file they came from, if any

    def controller_settings(self) -> Settings:
        """The :class:`aisra.settings.Settings` of a model driver."""
        return Settings().with_values(self.settings)


def default_suite() -> Suite:
    """25 worlds the demo never trains on: the built-in corridor and 24 generated ones, eight
    per level (two rooms, three clutter, two maze, one hall), walkers in seven of them."""
    worlds: list[SuiteWorld] = []
    walkers = {
        ("medium", "rooms", 1): 2,
        ("medium", "hall", 1): 3,
        ("hard", "rooms", 1): 2,
        ("hard", "clutter", 1): 2,
        ("hard", "clutter", 3): 2,
        ("hard", "maze", 2): 1,
        ("hard", "hall", 1): 4,
    }
    for level in LEVELS:
        for kind, count in (("rooms", 2), ("clutter", 3), ("maze", 2), ("hall", 1)):
            for seed in range(1, count + 1):
                spec = f"gen:{kind}:{level}:{seed}"
                worlds.append(SuiteWorld(spec, level, walkers.get((level, kind, seed), 0)))
        if level == "medium":
            worlds.append(SuiteWorld("corridor", level))
    return Suite("default", tuple(worlds))


def _count(raw: Any, what: str, source: Path, minimum: int) -> int:
    if isinstance(raw, bool) or not isinstance(raw, int) or raw < minimum:
        raise AisraError(f"{what} must be an integer ≥ {minimum}, got {raw!r}", source)
    return raw


def load_suite(path: Path | str) -> Suite:
    """A suite from its YAML file; every world is built once here so that errors show early."""
    from sim.yaml_file import read_yaml

    p = Path(path)
    raw = read_yaml(p, "suite file")
    if not isinstance(raw, dict):
        raise AisraError("a suite file holds a mapping with a 'worlds' list", p)
    unknown = set(raw) - {"name", "runs", "minutes", "seed", "worlds"}
    if unknown:
        raise AisraError(
            f"unknown key(s) {', '.join(sorted(map(str, unknown)))}; "
            "the keys are name, runs, minutes, seed, worlds",
            p,
        )
    runs = _count(raw.get("runs", DEFAULT_RUNS), "runs", p, 1)
    minutes = raw.get("minutes", DEFAULT_MINUTES)
    if (
        isinstance(minutes, bool)
        or not isinstance(minutes, int | float)
        or not (math.isfinite(minutes) and minutes > 0)
    ):
        raise AisraError(f"minutes must be a positive number, got {minutes!r}", p)
    seed = raw.get("seed", DEFAULT_SEED)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise AisraError(f"seed must be an integer ≥ 0, got {seed!r}", p)
    items = raw.get("worlds")
    if not isinstance(items, list) or not items:
        raise AisraError("'worlds' must be a non-empty list", p)
    worlds: list[SuiteWorld] = []
    for k, item in enumerate(items, start=1):
        if isinstance(item, str):
            item = {"world": item}
        if not isinstance(item, dict) or "world" not in item:
            raise AisraError(f"world {k}: give a name or a mapping with 'world'", p)
        extra = set(item) - {"world", "level", "walkers"}
        if extra:
            raise AisraError(
                f"world {k}: unknown key(s) {', '.join(sorted(map(str, extra)))}; "
                "a world takes world, level, walkers",
                p,
            )
        spec = str(item["world"])
        if spec.endswith((".yaml", ".yml")) and not Path(spec).is_absolute():
            spec = str((p.parent / spec).resolve())
        level = str(item.get("level", _level_of(spec)))
        walkers = _count(item.get("walkers", 0), f"world {k}: walkers", p, 0)
        worlds.append(SuiteWorld(spec, level, walkers))
    suite = Suite(str(raw.get("name", p.stem)), tuple(worlds), runs, float(minutes), seed)
    build_worlds(suite, source=p)
    return suite


def _level_of(spec: str) -> str:
    parts = spec.split(":")
    if len(parts) == 4 and parts[0] == "gen" and parts[2] in LEVELS:
        return parts[2]
    return "custom"


def build_worlds(
    suite: Suite, config: SimConfig | None = None, source: Path | str | None = None
) -> list[World]:
    """Every world of ``suite``, checked: it loads, has room for a start, and for its walkers."""
    from sim.walkers import random_walkers
    from sim.world import get_world

    cfg = config or SimConfig()
    out: list[World] = []
    for w in suite.worlds:
        try:
            world = get_world(w.spec)
        except AisraError as e:
            raise AisraError(f"world {w.spec!r}: {e}", source) from None
        if not (world.clearance_map >= cfg.reset_clearance).any():
            raise AisraError(
                f"world {w.spec!r} has no free place {cfg.reset_clearance:.2f} m from walls",
                source,
            )
        if w.walkers:
            try:
                random_walkers(world, w.walkers, w.walker_seed)
            except AisraError as e:
                raise AisraError(f"world {w.spec!r}: {e}", source) from None
        out.append(world)
    return out


def driver_specs(
    models: Sequence[str],
    references: Sequence[str],
    variants: Sequence[tuple[str, str | Path | None, Settings]] = (),
) -> list[DriverSpec]:
    """The models (named ``model``, or ``model:DIR`` when there are several), each once per
    settings variant, then the reference drivers. A variant is ``(name, parameter file,
    settings)`` (:func:`sim.settings_cli.settings_variants`), shown as ``NAME[name]`` when it
    has a name; none given: the defaults."""
    chosen = list(variants) or [("", None, Settings())]
    if len({v[0] for v in chosen}) != len(chosen):
        raise AisraError("two settings variants of the same name")
    specs: list[DriverSpec] = []
    names: set[str] = set()
    for m in models:
        if not (Path(m) / "model.onnx").is_file():
            raise AisraError("not a model directory (no model.onnx)", m)
        name = "model" if len(models) == 1 else f"model:{Path(m).resolve().name}"
        base, k = name, 2
        while name in names:
            name, k = f"{base}#{k}", k + 1
        names.add(name)
        model = str(Path(m).resolve())
        for tag, path, settings in chosen:
            shown = f"{name}[{tag}]" if tag else name
            source = None if path is None else str(path)
            specs.append(DriverSpec(shown, "model", model, settings.changed(), source))
    for r in references:
        if r not in REFERENCE_DRIVERS:
            raise AisraError(
                f"unknown driver {r!r}; the reference drivers are {', '.join(REFERENCE_DRIVERS)}"
            )
        specs.append(DriverSpec(r, r))
    if not specs:
        raise AisraError("nothing to drive: give --model or reference drivers")
    return specs


def make_driver(spec: DriverSpec, seed: int) -> Any:
    from sim.driver import BaselineDriver, ScriptedDriver
    from sim.explorer import ExplorerDriver

    if spec.kind == "model":
        from sim.drive import PolicyDriver

        driver: Any = PolicyDriver(str(spec.model), spec.controller_settings())
        driver.name = spec.name
        return driver
    if spec.kind == "scripted":
        return ScriptedDriver(seed=seed)
    if spec.kind == "explorer":
        return ExplorerDriver(seed=seed)
    if spec.kind == "baseline":
        return BaselineDriver()
    raise AisraError(f"unknown driver kind {spec.kind!r}")


@dataclass(frozen=True)
class Task:
    world_index: int
    run: int
    seed: int
    driver: DriverSpec
    world: World
    level: str
    walkers: int
    walker_seed: int
    minutes: float
    config: SimConfig = field(default_factory=SimConfig)
    keep_trajectory: bool = False


def run_episode(task: Task) -> dict[str, Any]:
    """One run of one driver in one world: its metrics (and, if asked, its path)."""
    from sim.coverage import coverage
    from sim.engine import Simulator
    from sim.walkers import random_walkers

    world = task.world
    walkers = random_walkers(world, task.walkers, task.walker_seed) if task.walkers else None
    sim = Simulator(world, task.config, seed=task.seed, walkers=walkers)
    driver = make_driver(task.driver, task.seed)
    ep = sim.run(driver, task.minutes * 60.0)
    s = ep.score()
    cov = coverage(
        world,
        ep.trajectory[:, 1:3],
        robot_radius=task.config.robot.radius,
        start_clearance=task.config.reset_clearance,
        minutes=ep.elapsed / 60.0,
    )
    metrics = {
        "interventions": s["interventions"],
        "collisions": s["collisions"],
        "dark_collisions": s["dark_collisions"],
        "walker_collisions": s["walker_collisions"],
        "stuck": s["stuck"],
        "walker_hits": s["walker_hits"],
        "success": int(s["interventions"] == 0),
        "autonomy_pct": s["autonomy_pct"],
        "distance_m": round(ep.distance, 3),
        "collisions_per_km": s["collisions_per_km"],
        "m_between_interventions": (
            None if s["interventions"] == 0 else round(ep.distance / s["interventions"], 3)
        ),
        "coverage_pct": round(cov["coverage_pct"], 3),
        "new_area_m2_per_min": round(cov["new_area_m2_per_min"], 4),
        "mean_speed_mps": s["mean_speed_mps"],
        "time_stopped_s": s["time_stopped_s"],
        "time_turning_in_place_s": s["time_turning_in_place_s"],
    }
    out: dict[str, Any] = {
        "world": world.name,
        "world_index": task.world_index,
        "level": task.level,
        "run": task.run,
        "seed": task.seed,
        "driver": task.driver.name,
        "elapsed_s": round(ep.elapsed, 3),
        "reachable_m2": round(cov["reachable_m2"], 3),
        "metrics": metrics,
        "events": [
            {"t": round(e.t, 2), "x": round(e.x, 3), "y": round(e.y, 3), "kind": e.kind}
            | ({"dark": True} if e.dark else {})
            for e in ep.events
        ],
        "wall_s": round(ep.wall_seconds, 3),
    }
    if task.keep_trajectory:
        out["trajectory"] = np.round(ep.trajectory[:, 1:3], 3).astype(np.float32)
        out["segments"] = list(ep.segments)
    return out


def make_tasks(
    suite: Suite, worlds: Sequence[World], drivers: Sequence[DriverSpec], config: SimConfig
) -> list[Task]:
    tasks = []
    for i, (sw, world) in enumerate(zip(suite.worlds, worlds, strict=True)):
        for k in range(suite.runs):
            for d in drivers:
                tasks.append(
                    Task(
                        world_index=i,
                        run=k,
                        seed=suite.seed + 100 * i + k,
                        driver=d,
                        world=world,
                        level=sw.level,
                        walkers=sw.walkers,
                        walker_seed=sw.walker_seed,
                        minutes=suite.minutes,
                        config=config,
                        keep_trajectory=k == 0,
                    )
                )
    return tasks


def run_suite(
    suite: Suite,
    drivers: Sequence[DriverSpec],
    *,
    jobs: int = 1,
    scheduler: str | None = None,
    config: SimConfig | None = None,
    quiet: bool = True,
    on_backend: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run every episode of ``suite`` and return the report (``suite.json``'s contents)."""
    import time

    from joblib import Parallel, delayed

    from training.parallel import fit_backend, joblib_progress

    cfg = config or SimConfig()
    worlds = build_worlds(suite, cfg)
    tasks = make_tasks(suite, worlds, drivers, cfg)
    t0 = time.perf_counter()
    with fit_backend(jobs, scheduler) as where:
        if on_backend is not None:
            on_backend(where)
        with joblib_progress(len(tasks), "suite episodes", disable=quiet):
            results = Parallel()(delayed(run_episode)(t) for t in tasks)
    wall = time.perf_counter() - t0
    from sim.suite_report import build_report

    return build_report(
        suite, worlds, drivers, list(results), config=cfg, wall_seconds=wall, backend=where
    )


def sim_config_dict(config: SimConfig) -> dict[str, Any]:
    return {
        "robot": asdict(config.robot),
        "laser": asdict(config.laser),
        "reset_clearance_m": config.reset_clearance,
        "stuck_seconds": config.stuck_seconds,
        "stuck_distance_m": config.stuck_distance,
    }


def with_overrides(
    suite: Suite,
    *,
    runs: int | None = None,
    minutes: float | None = None,
    seed: int | None = None,
    worlds: Sequence[str] | None = None,
    levels: Sequence[str] | None = None,
) -> Suite:
    """``suite`` with the command line's choices in place of the file's."""
    s = suite
    if worlds:
        s = replace(s, worlds=tuple(SuiteWorld(w, _level_of(w)) for w in worlds))
    if levels:
        bad = [lv for lv in levels if lv not in (*LEVELS, "custom")]
        if bad:
            raise AisraError(f"unknown level {bad[0]!r}; the levels are {', '.join(LEVELS)}")
        s = replace(s, worlds=tuple(w for w in s.worlds if w.level in levels))
        if not s.worlds:
            raise AisraError("no world of the suite has the levels asked for")
    if runs is not None:
        s = replace(s, runs=runs)
    if minutes is not None:
        s = replace(s, minutes=minutes)
    if seed is not None:
        s = replace(s, seed=seed)
    return s


__all__ = [
    "DRIVER_KINDS",
    "LEVELS",
    "REFERENCE_DRIVERS",
    "DriverSpec",
    "Suite",
    "SuiteWorld",
    "Task",
    "build_worlds",
    "default_suite",
    "driver_specs",
    "load_suite",
    "make_tasks",
    "run_episode",
    "run_suite",
    "with_overrides",
]
