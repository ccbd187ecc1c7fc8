"""``aisra-sim adapt``: does the node-side learner learn from a person's takeovers?

A model is deployed in a world; the teacher stands in for the person and takes over by a stated
rule (:class:`TakeoverRule`: a human-gated DAgger, the model drives until the teacher intervenes,
the teacher drives until the situation is resolved). While the teacher drives, each scan is a
correction for :class:`aisra.adaptive_policy.AdaptivePolicy` (RLS with forgetting, exactly the
node's learner and parameters), unless adaptation is off. Reported: takeovers per simulated minute,
with adaptation (for each λ) and without, over the same minutes from the same start and seed
(each adapted condition's ``paired`` figures: its takeovers against the unadapted run's), and
each adapted model's closed-loop score on the original world afterwards (what it forgot), next
to the unadapted model's there. :mod:`sim.adapt_compare` sums runs over deployments and seeds.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.adaptive_policy import AdaptivePolicy
from aisra.artifact import read_meta
from aisra.atomic import atomic_path
from aisra.control import TEACHER, UNUSABLE_SCAN, Controller
from aisra.scan import ScanGeometry
from aisra.settings import Settings
from sim.driver import Command, ScriptedDriver
from sim.engine import Driver, SimConfig, Simulator
from sim.world import World

RULES = ("disagree", "outcome")


@dataclass(frozen=True)
class TakeoverRule:
    """When the teacher takes over and when it hands back (``kind``).

    ``disagree`` (the first rule): takes over when the model's class differs from the teacher's
    for ``disagree_scans`` scans in a row (wrong), or at once when the model drives forward with a
    return nearer than ``danger_distance`` m ahead and disagrees (unsafe); hands back once it has
    driven ``min_hold_scans`` scans and the model's class has agreed with its own for
    ``resolve_scans`` scans in a row (the model keeps predicting while the teacher drives).

    ``outcome`` (what a person watching the robot reacts to, not the teacher's class): takes
    over when the model drives forward with a return nearer than ``danger_distance`` m ahead
    (about to hit something), or when it has not driven forward for ``stall_scans`` scans in a
    row (stuck, spinning on the spot, stopped by the safety layer); hands back once it has driven
    ``min_hold_scans`` scans and its own command has been forward for ``resolve_scans`` scans in
    a row (the way is open again).
    """

    kind: str = "disagree"
    disagree_scans: int = 3
    danger_distance: float = 0.30
    min_hold_scans: int = 5
    resolve_scans: int = 5
    stall_scans: int = 20

    def __post_init__(self) -> None:
        if self.kind not in RULES:
            raise ValueError(f"rule must be one of {', '.join(RULES)}, got {self.kind!r}")


class GatedAdaptDriver:
    """The model drives until the teacher intervenes by ``rule``; the teacher's scans are the
    corrections the learner adapts from when ``adapt``."""

    def __init__(
        self,
        model_dir: Path | str,
        teacher: Driver,
        *,
        adapt: bool,
        forgetting: float = 1.0,
        alpha: float = 1.0,
        max_drift: float = math.inf,
        rule: TakeoverRule | None = None,
        period: float = 0.2,
        settings: Settings | None = None,
        yaw_error: float = 0.0,
        replay: int = 0,
        accept_every: int = 0,
        tolerance: float = 0.02,
    ) -> None:
        self.yaw_error = float(yaw_error)
        self.policy = AdaptivePolicy(
            model_dir,
            intra_op_threads=1,
            forgetting=forgetting,
            alpha=alpha,
            max_drift=max_drift,
            replay=replay,
            accept_every=accept_every,
            tolerance=tolerance,
        )
        self.controller = Controller(self.policy, settings)
        self.teacher = teacher
        self.adapt = adapt
        self.rule = rule or TakeoverRule()
        self.period = period
        self.name = f"adapt λ={forgetting:g}" if adapt else "no adaptation"
        self.index = {c: i for i, c in enumerate(self.policy.classes)}
        self.scans = 0
        self.takeovers: list[float] = []  # simulated seconds of each takeover
        self.teacher_scans = 0
        self._teacher = False
        self._disagree = self._hold = self._agree = self._stall = 0

    def reset(self) -> None:
        self.controller.reset()
        self.teacher.reset()
        self._teacher = False
        self._disagree = self._hold = self._agree = self._stall = 0

    def decide(self, ranges: npt.NDArray[np.float32], geometry: ScanGeometry) -> Command:
        t = self.scans * self.period
        self.scans += 1
        seen = geometry
        if self.yaw_error:  # the laser turned on the robot, unbeknown to the model
            seen = replace(geometry, angle_min=geometry.angle_min + self.yaw_error)
        taught = self.teacher.decide(ranges, geometry)
        r = self.rule
        outcome = r.kind == "outcome"
        if self._teacher:
            return self._taught(ranges, seen, taught, outcome)
        d = self.controller.step(ranges, seen)
        agree = d.class_name == taught.name
        self._disagree = 0 if agree else self._disagree + 1
        self._stall = self._stall + 1 if d.linear <= 0.0 else 0
        near = d.linear > 0.0 and d.nearest_front < r.danger_distance
        if outcome:
            take = near or self._stall >= r.stall_scans
        else:
            take = (near and not agree) or self._disagree >= r.disagree_scans
        if take:
            # The model's command of this scan went out (the controller stepped on it); the
            # teacher drives from the next scan, as a person who reacts to what the robot did.
            self._teacher, self._hold, self._agree, self._stall = True, 0, 0, 0
            self.takeovers.append(t)
        return Command(d.class_name or d.reason, d.linear, d.angular)

    def _taught(
        self,
        ranges: npt.NDArray[np.float32],
        seen: ScanGeometry,
        taught: Command,
        outcome: bool,
    ) -> Command:
        """A scan the teacher drives: its command goes through the controller as the source
        (:data:`aisra.control.TEACHER`), so the safety monitor acts on it as on a person's
        teleop in the node; the model still predicts (its class is what hands back)."""
        d = self.controller.step(
            ranges, seen, command=(taught.linear, taught.angular), source=TEACHER
        )
        self.teacher_scans += 1
        self._hold += 1
        agree = d.class_name == taught.name
        resolved = taught.linear > 0.0 if outcome else agree
        self._agree = self._agree + 1 if resolved else 0
        cls = self.index.get(taught.name)
        usable = d.reason != UNUSABLE_SCAN
        if self.adapt and usable and cls is not None and self.policy.features is not None:
            self.policy.learn(cls)  # after the command is decided, as in the node
        r = self.rule
        if self._hold >= r.min_hold_scans and self._agree >= r.resolve_scans:
            self._teacher, self._disagree = False, 0
        return Command(taught.name, d.linear, d.angular, teacher=taught)

    def per_minute(self, minutes: float) -> list[int]:
        bins = math.ceil(minutes)
        counts = np.bincount(
            np.minimum((np.asarray(self.takeovers) // 60).astype(int), bins - 1), minlength=bins
        )
        return [int(c) for c in counts[:bins]]


def make_teacher(kind: str, seed: int) -> Driver:
    if kind == "explorer":
        from sim.explorer import ExplorerDriver

        return ExplorerDriver(seed=seed)
    return ScriptedDriver(seed=seed)


def plain_score(
    model_dir: Path,
    world: World,
    minutes: float,
    seed: int,
    config: SimConfig,
    settings: Settings | None = None,
) -> dict[str, Any]:
    from sim.drive import PolicyDriver

    driver = PolicyDriver(model_dir, settings)
    return Simulator(world, config, seed=seed).run(driver, minutes * 60).score()


def run_adapt(
    model_dir: Path | str,
    world: World,
    original: World,
    *,
    minutes: float = 30.0,
    lambdas: Sequence[float] = (1.0,),
    alpha: float = 1.0,
    max_drift: float = math.inf,
    teacher: str = "scripted",
    seed: int = 1,
    original_minutes: float = 10.0,
    config: SimConfig | None = None,
    rule: TakeoverRule | None = None,
    out_dir: Path | None = None,
    yaw_error: float = 0.0,
    settings: Settings | None = None,
    replay: int | None = None,
    accept_every: int | None = None,
    tolerance: float | None = None,
) -> dict[str, Any]:
    """The study; the adapted models are saved under ``out_dir`` (else a temporary dir).
    ``settings`` are the controller's, for every condition and score; the learner's are the
    study's own (``lambdas``, ``alpha``, ``max_drift``) and the safeguards ``replay``,
    ``accept_every``, ``tolerance`` (None: the node's defaults, :class:`Settings`)."""
    cfg = config or SimConfig()
    model_dir = Path(model_dir)
    node = Settings()
    n_replay = node.adapt_replay if replay is None else int(replay)
    n_accept = node.adapt_accept_every if accept_every is None else int(accept_every)
    tol = node.adapt_tolerance if tolerance is None else float(tolerance)
    guards: dict[str, Any] = {"replay": n_replay, "accept_every": n_accept, "tolerance": tol}
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        base = out_dir or Path(tmp)
        for lam in [None, *lambdas]:
            driver = GatedAdaptDriver(
                model_dir,
                make_teacher(teacher, seed),
                adapt=lam is not None,
                forgetting=1.0 if lam is None else lam,
                alpha=alpha,
                max_drift=max_drift,
                rule=rule,
                period=cfg.laser.period,
                settings=settings,
                yaw_error=yaw_error,
                replay=n_replay,
                accept_every=n_accept,
                tolerance=tol,
            )
            ep = Simulator(world, cfg, seed=seed).run(driver, minutes * 60.0)
            per_min = driver.per_minute(minutes)
            row: dict[str, Any] = {
                "condition": driver.name,
                "forgetting": lam,
                "takeovers": len(driver.takeovers),
                "takeovers_per_minute": per_min,
                "teacher_share": driver.teacher_scans / max(driver.scans, 1),
                "score": ep.score(),
            }
            if lam is not None:
                saved = base / f"adapted_{lam:g}"
                driver.policy.save(saved, {"simulated": True, "world": world.name})
                pol = driver.policy
                row |= {
                    "updates": pol.rls.updates,
                    "refused": pol.rls.refused,
                    "replayed": pol.rls.replayed,
                    "kept": pol.kept,
                    "undone": pol.undone,
                    "rehearsal_scans": 0 if pol.rehearsal is None else len(pol.rehearsal),
                    "rehearsal_agreement": pol.rehearsal_agreement(),
                    "drift": pol.rls.drift,
                    "corrections": dict(driver.policy.corrections),
                    "original_world_score": plain_score(
                        saved, original, original_minutes, seed, cfg, settings
                    ),
                }
            rows.append(row)
        before = plain_score(model_dir, original, original_minutes, seed, cfg, settings)
    for row in rows[1:]:
        row["paired"] = paired_run(rows[0], row, before)
    return {
        "model": str(model_dir),
        "world": world.name,
        "original_world": original.name,
        "minutes": minutes,
        "original_minutes": original_minutes,
        "teacher": teacher,
        "seed": seed,
        "alpha": alpha,
        "max_drift": None if math.isinf(max_drift) else max_drift,
        **guards,
        "laser_yaw_unknown_to_the_model": yaw_error,
        "rule": asdict(rule or TakeoverRule()),
        "settings": (settings or Settings()).changed(),
        "goal": GOAL,
        "kind": read_meta(model_dir).kind,
        "original_world_score_unadapted": before,
        "conditions": rows,
    }


GOAL = (
    "over deployments x seeds (aisra-sim adapt-compare): adapted takeovers at most 0.6x the "
    "unadapted ones with the paired interval below 1; no deployment worse than unadapted beyond "
    "its own noise; original-world autonomy within 2 points of the unadapted model's; turning "
    "on the spot at most 1.5x unadapted"
)


def paired_run(
    unadapted: dict[str, Any], adapted: dict[str, Any], original_unadapted: dict[str, Any]
) -> dict[str, Any]:
    """One run's paired figures: the adapted condition against the unadapted one over the same
    minutes from the same start and seed."""
    a, u = int(adapted["takeovers"]), int(unadapted["takeovers"])
    ta = float(adapted["score"]["time_turning_in_place_s"])
    tu = float(unadapted["score"]["time_turning_in_place_s"])
    return {
        "takeovers_adapted": a,
        "takeovers_unadapted": u,
        "takeovers_difference": a - u,
        "takeovers_ratio": None if u == 0 else a / u,
        "turning_in_place_s_adapted": ta,
        "turning_in_place_s_unadapted": tu,
        "original_autonomy_difference": float(adapted["original_world_score"]["autonomy_pct"])
        - float(original_unadapted["autonomy_pct"]),
    }


def plot_takeovers(result: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for row in result["conditions"]:
        pm = row["takeovers_per_minute"]
        ax.plot(np.arange(1, len(pm) + 1), pm, marker="o", ms=3, label=row["condition"])
    ax.set_xlabel("simulated minute of the deployment")
    ax.set_ylabel("takeovers per minute")
    ax.set_title(f"{Path(result['model']).name} in {result['world']} ({result['teacher']} teacher)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)


def shift_name(result: dict[str, Any]) -> str:
    """The deployment a result is of: its world, teacher and laser turn."""
    parts = [f"{result['world']}", f"{result['teacher']} teacher"]
    yaw = float(result.get("laser_yaw_unknown_to_the_model") or 0.0)
    if yaw:
        parts.append(f"laser turned {yaw:g} rad")
    return ", ".join(parts)


def plot_takeovers_mean(
    results: Sequence[dict[str, Any]],
    path: Path,
    conditions: Sequence[str] = ("no adaptation", "adapt λ=1", "adapt λ=0.99"),
) -> None:
    """One panel per shift (:func:`shift_name`), one line per model kind and condition: the mean
    over the results (seeds) of the takeovers per minute."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels: dict[str, dict[tuple[str, str], list[list[int]]]] = {}
    for r in results:
        lines = panels.setdefault(shift_name(r), {})
        for row in r["conditions"]:
            if row["condition"] in conditions:
                key = (str(r.get("kind", Path(r["model"]).name)), row["condition"])
                lines.setdefault(key, []).append(row["takeovers_per_minute"])
    fig, axes = plt.subplots(
        1, len(panels), figsize=(4 * len(panels), 3.6), sharey=True, squeeze=False
    )
    styles = ["-", "--", ":", "-."]
    for ax, (title, lines) in zip(axes[0], sorted(panels.items()), strict=True):
        kinds = sorted({k for k, _ in lines})
        for (kind, cond), runs in sorted(lines.items()):
            n = min(len(pm) for pm in runs)
            mean = np.mean([pm[:n] for pm in runs], axis=0)
            ax.plot(
                np.arange(1, n + 1),
                mean,
                styles[kinds.index(kind) % len(styles)],
                color=f"C{list(conditions).index(cond)}",
                lw=1.3,
                label=f"{kind.upper()} {cond} ({len(runs)} seeds)",
            )
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("simulated minute")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("takeovers per minute (mean over seeds)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=72)
    plt.close(fig)


__all__ = [
    "RULES",
    "GatedAdaptDriver",
    "TakeoverRule",
    "plot_takeovers",
    "plot_takeovers_mean",
    "run_adapt",
    "shift_name",
]
