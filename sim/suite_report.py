"""The suite's report: aggregates with 95 % intervals, paired verdicts, ``suite.md`` and figures."""

from __future__ import annotations

import contextlib
import itertools
import platform
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sim.drive import text_table
from sim.plot import draw_map
from sim.suite_stats import mean_ci, paired, pooled_ratio_ci, wilson

if TYPE_CHECKING:
    from sim.engine import SimConfig
    from sim.suite import DriverSpec, Suite
    from sim.world import World

MEAN_METRICS = (
    "coverage_pct",
    "new_area_m2_per_min",
    "interventions",
    "collisions",
    "walker_collisions",
    "stuck",
    "walker_hits",
    "autonomy_pct",
    "distance_m",
    "mean_speed_mps",
    "time_stopped_s",
    "time_turning_in_place_s",
)
# metric, higher is better
COMPARED: tuple[tuple[str, bool], ...] = (
    ("coverage_pct", True),
    ("interventions", False),
    ("success", True),
    ("collisions", False),
    ("autonomy_pct", True),
    ("distance_m", True),
    ("time_stopped_s", False),
    ("time_turning_in_place_s", False),
)
LABELS = {
    "coverage_pct": "coverage (%)",
    "new_area_m2_per_min": "new area (m²/min)",
    "interventions": "interventions per run",
    "collisions": "collisions per run",
    "walker_collisions": "of them with walkers",
    "stuck": "stuck per run",
    "walker_hits": "walker hits on a standing robot",
    "success": "success rate (%)",
    "autonomy_pct": "autonomy (%)",
    "distance_m": "distance per run (m)",
    "collisions_per_km": "collisions per km",
    "m_between_interventions": "m between interventions",
    "mean_speed_mps": "mean speed (m/s)",
    "time_stopped_s": "time stopped (s)",
    "time_turning_in_place_s": "turning in place (s)",
}
DEFINITIONS = {
    "coverage_pct": "share of the world's reachable free area (free cells within 0.5 m of "
    "where the robot's centre can go) whose cell centres came within 0.5 m of the robot",
    "new_area_m2_per_min": "covered area (m²) per simulated minute",
    "success": "share of runs with no intervention (Wilson 95 % interval)",
    "interventions": "collisions (the robot drove into a wall or a walker) + stuck (30 s "
    "within 0.25 m); a walker running into a robot that stood still is a walker hit, apart",
    "autonomy_pct": "(1 - interventions * 6 s / elapsed s) * 100, floored at 0",
    "collisions_per_km": "collisions / km pooled over runs (bootstrap 95 % interval)",
    "m_between_interventions": "distance / interventions pooled over runs (bootstrap 95 % "
    "interval); null when no run had an intervention",
    "ci": "95 % Student t interval of the mean over runs, unless said otherwise",
    "paired": "mean of the run-by-run differences over shared starts, its t interval and the "
    "Wilcoxon signed-rank p; a driver is better when the interval excludes 0 on its side",
}


def aggregate(runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Every metric over ``runs`` (one driver's), with its 95 % interval."""
    m = [r["metrics"] for r in runs]
    out: dict[str, Any] = {}
    for k in MEAN_METRICS:
        ci = mean_ci([x[k] for x in m])
        # every one of these is ≥ 0 (and the percentages ≤ 100): so is its interval
        if ci["lo"] is not None:
            ci["lo"] = max(0.0, ci["lo"])
            if k.endswith("_pct"):
                ci["hi"] = min(100.0, ci["hi"])
        out[k] = ci
    out["success"] = wilson(sum(x["success"] for x in m), len(m))
    dist = [x["distance_m"] for x in m]
    out["collisions_per_km"] = pooled_ratio_ci([x["collisions"] for x in m], dist, scale=1000.0)
    out["m_between_interventions"] = pooled_ratio_ci(dist, [x["interventions"] for x in m])
    out["runs"] = len(m)
    out["total_distance_m"] = float(sum(dist))
    return out


def _key(r: dict[str, Any]) -> tuple[int, int]:
    return (int(r["world_index"]), int(r["run"]))


def compare(runs: Sequence[dict[str, Any]], names: Sequence[str]) -> list[dict[str, Any]]:
    """Each pair of drivers on each compared metric, over the starts both drove."""
    by: dict[str, dict[tuple[int, int], dict[str, Any]]] = {n: {} for n in names}
    for r in runs:
        by[r["driver"]][_key(r)] = r["metrics"]
    out = []
    for a, b in itertools.combinations(names, 2):
        shared = sorted(set(by[a]) & set(by[b]))
        for metric, higher in COMPARED:
            res = paired(
                [float(by[a][k][metric]) for k in shared],
                [float(by[b][k][metric]) for k in shared],
                higher,
            )
            better = {"a": a, "b": b}.get(res.pop("better"))
            out.append({"a": a, "b": b, "metric": metric, **res, "better": better})
    return out


def _find(comps: Sequence[dict[str, Any]], a: str, b: str, metric: str) -> dict[str, Any] | None:
    """The comparison of ``a`` with ``b`` (sign as ``a − b``)."""
    for c in comps:
        if c["metric"] != metric:
            continue
        if (c["a"], c["b"]) == (a, b):
            return c
        if (c["a"], c["b"]) == (b, a):
            flip = dict(c)
            flip["a"], flip["b"] = a, b
            for k in ("mean_diff",):
                flip[k] = None if c[k] is None else -c[k]
            flip["lo"] = None if c["hi"] is None else -c["hi"]
            flip["hi"] = None if c["lo"] is None else -c["lo"]
            return flip
    return None


def _diff(c: dict[str, Any], unit: str = "") -> str:
    if c["mean_diff"] is None:
        return "n/a"
    ci = "" if c["lo"] is None else f", 95 % CI {c['lo']:+.2f} to {c['hi']:+.2f}"
    return f"{c['mean_diff']:+.2f}{unit}{ci}"


def headline(
    overall: dict[str, dict[str, Any]],
    comps: Sequence[dict[str, Any]],
    drivers: Sequence[DriverSpec],
) -> list[str]:
    """The verdict in words: does each model beat the baseline on coverage at no more
    interventions, and how close does it come to its teachers."""
    names = [d.name for d in drivers]
    models = [d.name for d in drivers if d.kind == "model"]
    teachers = [n for n in ("scripted", "explorer") if n in names]
    lines: list[str] = []
    subjects = models or [n for n in ("explorer", "scripted") if n in names]
    for m in subjects:
        if "baseline" in names and m != "baseline":
            cov = _find(comps, m, "baseline", "coverage_pct")
            iv = _find(comps, m, "baseline", "interventions")
            assert cov is not None and iv is not None
            more_cov = cov["better"] == m
            no_more = iv["better"] != "baseline"
            verdict = "beats" if (more_cov and no_more) else "does not beat"
            why = ""
            if not more_cov:
                why = " (no more coverage shown)"
            elif not no_more:
                why = " (more interventions)"
            lines.append(
                f"{m} {verdict} the baseline on coverage at no more interventions{why}: "
                f"coverage {_diff(cov, ' pp')}, interventions per run {_diff(iv)}"
            )
        if models:
            for t in teachers:
                mc, tc = overall[m]["coverage_pct"]["mean"], overall[t]["coverage_pct"]["mean"]
                mi, ti = overall[m]["interventions"]["mean"], overall[t]["interventions"]["mean"]
                share = "n/a" if not tc else f"{100 * mc / tc:.0f} %"
                lines.append(
                    f"{m} reaches {share} of the {t} teacher's coverage ({mc:.1f} vs "
                    f"{tc:.1f} %), interventions per run {mi:.2f} vs {ti:.2f}"
                )
    if "scripted" in names and "explorer" in names:
        c = _find(comps, "explorer", "scripted", "coverage_pct")
        assert c is not None
        lines.append(f"memory (explorer − scripted teacher): coverage {_diff(c, ' pp')}")
    return lines


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for dist in ("aisra", "numpy", "scipy", "onnxruntime", "joblib", "dask", "distributed"):
        with contextlib.suppress(PackageNotFoundError):
            out[dist] = version(dist)
    return out


def build_report(
    suite: Suite,
    worlds: Sequence[World],
    drivers: Sequence[DriverSpec],
    results: Sequence[dict[str, Any]],
    *,
    config: SimConfig,
    wall_seconds: float,
    backend: str,
) -> dict[str, Any]:
    from sim.suite import sim_config_dict

    names = [d.name for d in drivers]
    runs = sorted(results, key=lambda r: (r["world_index"], r["run"], names.index(r["driver"])))
    reach = {r["world_index"]: r["reachable_m2"] for r in runs}
    seen: dict[str, int] = {}
    unique = []
    for w in worlds:  # two maps with the same file name stay apart
        seen[w.name] = seen.get(w.name, 0) + 1
        unique.append(w.name if seen[w.name] == 1 else f"{w.name}#{seen[w.name]}")
    world_list = [
        {
            "index": i,
            "name": unique[i],
            "spec": sw.spec,
            "level": sw.level,
            "walkers": sw.walkers,
            "walker_seed": sw.walker_seed,
            "size_m": [round(v, 3) for v in w.size],
            "resolution_m": w.resolution,
            "reachable_m2": reach.get(i),
            "run_seeds": [suite.seed + 100 * i + k for k in range(suite.runs)],
        }
        for i, (sw, w) in enumerate(zip(suite.worlds, worlds, strict=True))
    ]

    def of(pred: Any, name: str) -> list[dict[str, Any]]:
        return [r for r in runs if r["driver"] == name and pred(r)]

    overall = {n: aggregate(of(lambda r: True, n)) for n in names}
    per_level = {
        lv: {n: aggregate(of(lambda r, lv=lv: r["level"] == lv, n)) for n in names}
        for lv in dict.fromkeys(sw.level for sw in suite.worlds)
    }
    per_world = {
        wl["name"]: {
            n: aggregate(of(lambda r, i=wl["index"]: r["world_index"] == i, n)) for n in names
        }
        for wl in world_list
    }
    comps = compare(runs, names)
    sim_s = sum(r["elapsed_s"] for r in runs)
    episode_wall = sum(r["wall_s"] for r in runs)
    speed: dict[str, Any] = {}
    for n in names:
        mine = [r for r in runs if r["driver"] == n]
        wall = sum(r["wall_s"] for r in mine)
        speed[n] = None if wall <= 0 else round(sum(r["elapsed_s"] for r in mine) / wall, 1)
    public_runs = [
        {k: v for k, v in r.items() if k not in ("trajectory", "segments")} for r in runs
    ]
    return {
        "suite": {
            "name": suite.name,
            "runs_per_world": suite.runs,
            "minutes_per_run": suite.minutes,
            "seed": suite.seed,
            "worlds": len(world_list),
        },
        "headline": headline(overall, comps, drivers),
        "drivers": [
            {
                "name": d.name,
                "kind": d.kind,
                "model": d.model,
                # the controller's settings that differ from the defaults ({}: the defaults)
                "settings": dict(d.settings) if d.kind == "model" else None,
                "params_file": d.params_file,
            }
            for d in drivers
        ],
        "worlds": world_list,
        "overall": overall,
        "per_level": per_level,
        "per_world": per_world,
        "comparisons": comps,
        "runs": public_runs,
        "definitions": DEFINITIONS,
        "sim": sim_config_dict(config),
        "timing": {
            "backend": backend,
            "wall_s": round(wall_seconds, 2),
            "simulated_s": round(sim_s, 1),
            "episode_wall_s": round(episode_wall, 2),
            "sim_s_per_wall_s_per_core": speed,
        },
        "versions": _versions(),
        "_trajectories": {
            (r["world_index"], r["driver"]): (r["trajectory"], r["segments"], r["events"])
            for r in runs
            if "trajectory" in r
        },
    }


# --- text -------------------------------------------------------------------------------------


def _fmt(ci: dict[str, Any], scale: float = 1.0, digits: int = 1) -> str:
    if ci["mean"] is None:
        return "—"
    s = f"{scale * ci['mean']:.{digits}f}"
    if ci.get("lo") is not None:
        s += f" [{scale * ci['lo']:.{digits}f}, {scale * ci['hi']:.{digits}f}]"
    return s


TABLE_METRICS: tuple[tuple[str, float, int], ...] = (
    ("coverage_pct", 1.0, 1),
    ("new_area_m2_per_min", 1.0, 2),
    ("success", 100.0, 0),
    ("interventions", 1.0, 2),
    ("collisions", 1.0, 2),
    ("walker_collisions", 1.0, 2),
    ("stuck", 1.0, 2),
    ("walker_hits", 1.0, 2),
    ("autonomy_pct", 1.0, 1),
    ("collisions_per_km", 1.0, 2),
    ("m_between_interventions", 1.0, 0),
    ("distance_m", 1.0, 1),
    ("mean_speed_mps", 1.0, 3),
    ("time_stopped_s", 1.0, 1),
    ("time_turning_in_place_s", 1.0, 1),
)


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def overall_table(report: dict[str, Any]) -> str:
    names = [d["name"] for d in report["drivers"]]
    rows = []
    for key, scale, digits in TABLE_METRICS:
        cells = [LABELS[key]]
        for n in names:
            ci = report["overall"][n][key]
            if key == "m_between_interventions" and ci["mean"] is None:
                cells.append(f"> {report['overall'][n]['total_distance_m']:.0f} (none)")
            else:
                cells.append(_fmt(ci, scale, digits))
        rows.append(cells)
    return _table(["metric (mean [95 % CI])", *names], rows)


def verdict_table(report: dict[str, Any]) -> str:
    rows = []
    for c in report["comparisons"]:
        ci = "—" if c["lo"] is None else f"[{c['lo']:+.2f}, {c['hi']:+.2f}]"
        p = "—" if c["p_wilcoxon"] is None else f"{c['p_wilcoxon']:.3g}"
        diff = "—" if c["mean_diff"] is None else f"{c['mean_diff']:+.2f}"
        rows.append(
            [f"{c['a']} − {c['b']}", LABELS[c["metric"]], diff, ci, p, c["better"] or "neither"]
        )
    return _table(["pair", "metric", "mean difference", "95 % CI", "Wilcoxon p", "better"], rows)


def settings_lines(report: dict[str, Any]) -> list[str]:
    """Per model driver, the controller settings it used that are not the defaults (and the
    parameter file they came from); none when every model driver used the defaults."""
    from aisra.settings import yaml_value

    models = [d for d in report["drivers"] if d["kind"] == "model"]
    if not any(d.get("settings") or d.get("params_file") for d in models):
        return []
    lines = []
    for d in models:
        changed = ", ".join(f"{k} {yaml_value(v)}" for k, v in (d.get("settings") or {}).items())
        source = f" ({d['params_file']})" if d.get("params_file") else ""
        lines.append(f"{d['name']}{source}: {changed or 'the defaults'}")
    return lines


def markdown(report: dict[str, Any]) -> str:
    s = report["suite"]
    names = [d["name"] for d in report["drivers"]]
    t = report["timing"]
    out = [
        f"# Suite {s['name']!r}: {s['worlds']} worlds × {s['runs_per_world']} runs × "
        f"{s['minutes_per_run']:g} simulated minutes",
        "",
        *[f"- **{line}**" for line in report["headline"]],
        "",
        *_settings_section(report),
        "## Over the suite",
        "",
        overall_table(report),
        "",
        "## By level (coverage %, interventions per run, success %)",
        "",
    ]
    rows = []
    for lv, per in report["per_level"].items():
        rows.append(
            [lv]
            + [
                f"{_fmt(per[n]['coverage_pct'])} · {_fmt(per[n]['interventions'], digits=2)} · "
                f"{_fmt(per[n]['success'], 100.0, 0)}"
                for n in names
            ]
        )
    out += [
        _table(["level", *names], rows),
        "",
        "## By world (coverage %, interventions per run)",
        "",
    ]
    rows = []
    for wl in report["worlds"]:
        per = report["per_world"][wl["name"]]
        rows.append(
            [
                f"{wl['name']} ({wl['level']}"
                + (f", walkers {wl['walkers']})" if wl["walkers"] else ")")
            ]
            + [
                f"{_fmt(per[n]['coverage_pct'])} · {per[n]['interventions']['mean']:.2f}"
                for n in names
            ]
        )
    out += [_table(["world", *names], rows), "", "## Paired comparisons over shared starts", ""]
    out += [verdict_table(report), ""]
    speed = ", ".join(f"{n} {v}×" for n, v in t["sim_s_per_wall_s_per_core"].items())
    out += [
        "## Timing",
        "",
        f"{t['simulated_s']:.0f} simulated s in {t['wall_s']:.1f} s wall ({t['backend']}); "
        f"simulated s per wall s per core: {speed}.",
        "",
    ]
    return "\n".join(out)


def _settings_section(report: dict[str, Any]) -> list[str]:
    lines = settings_lines(report)
    if not lines:
        return []
    return [
        "## Controller settings (those not at their defaults)",
        "",
        *[f"- {x}" for x in lines],
        "",
    ]


def summary_text(report: dict[str, Any]) -> str:
    """What the command prints: the headline and the main metrics per driver."""
    names = [d["name"] for d in report["drivers"]]
    keys = ("coverage_pct", "success", "interventions", "collisions_per_km", "autonomy_pct")
    rows = [["metric", *names]]
    for key in keys:
        scale = 100.0 if key == "success" else 1.0
        digits = 2 if key in ("interventions", "collisions_per_km") else 1
        rows.append([LABELS[key], *(_fmt(report["overall"][n][key], scale, digits) for n in names)])
    lines = text_table(rows)
    s = report["suite"]
    head = (
        f"suite {s['name']!r}: {s['worlds']} worlds × {s['runs_per_world']} runs × "
        f"{s['minutes_per_run']:g} min (mean [95 % CI] over runs)"
    )
    settings = [f"settings: {line}" for line in settings_lines(report)]
    return "\n".join([head, *lines, *settings, "", *[f"verdict: {h}" for h in report["headline"]]])


# --- figures ----------------------------------------------------------------------------------


def plot_bars(report: dict[str, Any], out: Path) -> Path:
    """Per-world bars of coverage, interventions and success per driver, with 95 % intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aisra.atomic import atomic_path

    names = [d["name"] for d in report["drivers"]]
    worlds = [w["name"] for w in report["worlds"]]
    panels = (("coverage_pct", 1.0), ("interventions", 1.0), ("success", 100.0))
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(max(8.0, 0.45 * len(worlds) * len(names) ** 0.5 + 3), 9.5),
        squeeze=False,
    )  # fmt: skip
    x = np.arange(len(worlds))
    width = 0.8 / len(names)
    for ax, (key, scale) in zip(axes[:, 0], panels, strict=True):
        for j, n in enumerate(names):
            cis = [report["per_world"][w][n][key] for w in worlds]
            mean = np.array([scale * (c["mean"] or 0.0) for c in cis])
            lo = np.array(
                [scale * (c["lo"] if c["lo"] is not None else c["mean"] or 0.0) for c in cis]
            )
            hi = np.array(
                [scale * (c["hi"] if c["hi"] is not None else c["mean"] or 0.0) for c in cis]
            )
            err = np.vstack([np.maximum(mean - lo, 0), np.maximum(hi - mean, 0)])
            ax.bar(x + (j - (len(names) - 1) / 2) * width, mean, width, yerr=err, label=n,
                   capsize=1.5, error_kw={"lw": 0.6})  # fmt: skip
        ax.set_ylabel(LABELS[key], fontsize=8)
        ax.set_xticks(x)
        ax.set_xticklabels(worlds, rotation=60, ha="right", fontsize=7)
        ax.grid(axis="y", lw=0.3)
    axes[0, 0].legend(fontsize=7, ncol=len(names))
    s = report["suite"]
    axes[0, 0].set_title(
        f"suite {s['name']!r}: {s['runs_per_world']} runs × {s['minutes_per_run']:g} min per "
        "world (95 % intervals)",
        fontsize=9,
    )
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    plt.close(fig)
    return out


def plot_trajectories(
    report: dict[str, Any], worlds: Sequence[World], out: Path, max_worlds: int = 30
) -> Path:
    """A grid of first-run paths: one row per world, one column per driver."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aisra.atomic import atomic_path
    from sim.plot import EVENT_STYLES

    names = [d["name"] for d in report["drivers"]]
    trajs = report.get("_trajectories", {})
    shown = list(enumerate(worlds))[:max_worlds]
    fig, axes = plt.subplots(
        len(shown), len(names), figsize=(2.3 * len(names), 2.0 * len(shown)), squeeze=False
    )
    for row, (i, world) in enumerate(shown):
        for col, n in enumerate(names):
            ax = axes[row, col]
            draw_map(ax, world)
            got = trajs.get((i, n))
            if got is not None:
                xy, segments, events = got
                bounds = [*segments, len(xy)]
                for a, b in itertools.pairwise(bounds):
                    if b > a:
                        ax.plot(xy[a:b, 0], xy[a:b, 1], lw=0.5, color="tab:blue")
                for kind, style in EVENT_STYLES.items():
                    ev = [e for e in events if e["kind"] == kind]
                    if ev:
                        st = dict(style, ms=4)
                        ax.plot([e["x"] for e in ev], [e["y"] for e in ev], linestyle="none", **st)
            wname = report["worlds"][i]["name"]
            cov = report["per_world"][wname][n]["coverage_pct"]["mean"]
            ax.set_title(f"{n} · {wname}\ncoverage {cov:.0f} % (mean)", fontsize=6)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_aspect("equal")
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=70)
    plt.close(fig)
    return out


def write_outputs(report: dict[str, Any], worlds: Sequence[World], out_dir: Path) -> list[Path]:
    """``suite.json``, ``suite.md``, ``suite_bars.png`` and ``suite_trajectories.png``."""
    from aisra.atomic import write_json, write_text

    out_dir.mkdir(parents=True, exist_ok=True)
    public = {k: v for k, v in report.items() if not k.startswith("_")}
    paths = [out_dir / "suite_bars.png", out_dir / "suite_trajectories.png"]
    plot_bars(report, paths[0])
    plot_trajectories(report, worlds, paths[1])
    write_text(out_dir / "suite.md", markdown(report))
    write_json(out_dir / "suite.json", public)
    return [out_dir / "suite.json", out_dir / "suite.md", *paths]


__all__ = [
    "aggregate",
    "build_report",
    "compare",
    "headline",
    "markdown",
    "summary_text",
    "write_outputs",
]
