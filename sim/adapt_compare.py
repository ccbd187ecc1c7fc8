"""``aisra-sim adapt-compare``: the paired measure of learning from takeovers.

Each ``adapt.json`` (:func:`sim.adapt.run_adapt`) is one unit: a deployment (world, teacher,
laser turn: :func:`sim.adapt.shift_name`) and a seed, where every condition drove the same
minutes from the same start. Over the units, for each adapted condition:

- the takeovers ratio ``Σ adapted / Σ unadapted`` with a paired percentile bootstrap over the
  units (a resample draws whole units, both conditions together:
  :func:`sim.suite_stats.pooled_ratio_ci`);
- per deployment, the mean over its seeds of ``adapted − unadapted`` takeovers with its t
  interval (:func:`sim.suite_stats.paired`): *worse beyond its noise* when the interval lies
  above 0;
- turning on the spot, ``Σ adapted / Σ unadapted`` seconds, bootstrapped the same way;
- the original world's autonomy, adapted minus unadapted points, its mean and t interval.

:func:`goals` checks them against the issue's goals (:data:`sim.adapt.GOAL`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sim.adapt import shift_name
from sim.suite_stats import mean_ci, paired, pooled_ratio_ci

RATIO_GOAL, AUTONOMY_POINTS, TURNING_GOAL = 0.6, 2.0, 1.5


def _units(results: Sequence[dict[str, Any]], condition: str) -> list[dict[str, Any]]:
    units = []
    for r in results:
        rows = {row["condition"]: row for row in r["conditions"]}
        if condition not in rows or "no adaptation" not in rows:
            continue
        a, u = rows[condition], rows["no adaptation"]
        units.append(
            {
                "deployment": shift_name(r),
                "seed": r["seed"],
                "adapted": int(a["takeovers"]),
                "unadapted": int(u["takeovers"]),
                "turn_adapted": float(a["score"]["time_turning_in_place_s"]),
                "turn_unadapted": float(u["score"]["time_turning_in_place_s"]),
                "autonomy_difference": float(a["original_world_score"]["autonomy_pct"])
                - float(r["original_world_score_unadapted"]["autonomy_pct"]),
                "kept": a.get("kept"),
                "undone": a.get("undone"),
            }
        )
    return units


def conditions_of(results: Sequence[dict[str, Any]]) -> list[str]:
    """The adapted conditions, in their first appearance's order."""
    seen: list[str] = []
    for r in results:
        for row in r["conditions"]:
            if row["condition"] != "no adaptation" and row["condition"] not in seen:
                seen.append(row["condition"])
    return seen


def compare(results: Sequence[dict[str, Any]], condition: str) -> dict[str, Any]:
    """The paired measure of ``condition`` against no adaptation over ``results`` (see the
    module doc); raises ValueError when no result has both."""
    units = _units(results, condition)
    if not units:
        raise ValueError(f"no result has both {condition!r} and 'no adaptation'")
    seen = {(u["deployment"], u["seed"]) for u in units}
    if len(seen) != len(units):
        raise ValueError("the same deployment and seed appear twice")
    a = [u["adapted"] for u in units]
    b = [u["unadapted"] for u in units]
    deployments = []
    for name in dict.fromkeys(u["deployment"] for u in units):
        mine = [u for u in units if u["deployment"] == name]
        diff = paired(
            [u["adapted"] for u in mine], [u["unadapted"] for u in mine], higher_is_better=False
        )
        deployments.append(
            {
                "deployment": name,
                "seeds": len(mine),
                "adapted": sum(u["adapted"] for u in mine),
                "unadapted": sum(u["unadapted"] for u in mine),
                "difference": diff,
                "worse_beyond_noise": diff["better"] == "b",
            }
        )
    return {
        "condition": condition,
        "units": len(units),
        "takeovers_adapted": sum(a),
        "takeovers_unadapted": sum(b),
        "takeovers_ratio": pooled_ratio_ci(a, b),
        "turning_ratio": pooled_ratio_ci(
            [u["turn_adapted"] for u in units], [u["turn_unadapted"] for u in units]
        ),
        "original_autonomy_difference": mean_ci([u["autonomy_difference"] for u in units]),
        "kept": sum(u["kept"] or 0 for u in units),
        "undone": sum(u["undone"] or 0 for u in units),
        "deployments": deployments,
        "per_unit": units,
    }


def goals(c: dict[str, Any]) -> dict[str, bool | None]:
    """Each goal met (True), missed (False) or not measurable (None: no unadapted takeovers)."""
    ratio, turning = c["takeovers_ratio"], c["turning_ratio"]
    autonomy = c["original_autonomy_difference"]["mean"]
    return {
        "takeovers_at_most_0.6x": None if ratio["mean"] is None else ratio["mean"] <= RATIO_GOAL,
        "paired_interval_below_1": None if ratio["hi"] is None else ratio["hi"] < 1.0,
        "no_deployment_worse_beyond_noise": not any(
            d["worse_beyond_noise"] for d in c["deployments"]
        ),
        "original_autonomy_within_2_points": None
        if autonomy is None
        else autonomy >= -AUTONOMY_POINTS,
        "turning_at_most_1.5x": None
        if turning["mean"] is None
        else turning["mean"] <= TURNING_GOAL,
    }


def _num(x: float | None, fmt: str = ".2f") -> str:
    return "—" if x is None else format(x, fmt)


def format_compare(c: dict[str, Any]) -> str:
    """A Markdown table per condition: the totals, then one row per deployment."""
    r, t, au = c["takeovers_ratio"], c["turning_ratio"], c["original_autonomy_difference"]
    lines = [
        f"{c['condition']}: {c['units']} units, takeovers {c['takeovers_adapted']} adapted / "
        f"{c['takeovers_unadapted']} unadapted = {_num(r['mean'])} "
        f"[{_num(r['lo'])}, {_num(r['hi'])}]; turning on the spot ×{_num(t['mean'])} "
        f"[{_num(t['lo'])}, {_num(t['hi'])}]; original-world autonomy "
        f"{_num(au['mean'], '+.1f')} points [{_num(au['lo'], '+.1f')}, "
        f"{_num(au['hi'], '+.1f')}]; blocks kept {c['kept']}, undone {c['undone']}",
        "",
        "| deployment | seeds | adapted | unadapted | mean difference [95 %] "
        "| worse beyond noise |",
        "|---|---|---|---|---|---|",
    ]
    for d in c["deployments"]:
        diff = d["difference"]
        lines.append(
            f"| {d['deployment']} | {d['seeds']} | {d['adapted']} | {d['unadapted']} | "
            f"{_num(diff['mean_diff'], '+.1f')} [{_num(diff['lo'], '+.1f')}, "
            f"{_num(diff['hi'], '+.1f')}] | {'yes' if d['worse_beyond_noise'] else 'no'} |"
        )
    met = goals(c)
    lines += ["", "goals: " + ", ".join(f"{k} {v}" for k, v in met.items())]
    return "\n".join(lines)


__all__ = ["compare", "conditions_of", "format_compare", "goals"]
