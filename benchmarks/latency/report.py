"""The results as ratios against the budgets, a text table, and ``bench.md``."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from benchmarks.latency.timing import SUMMARY_KEYS

SCAN_BUDGET_MS = 200.0  # the LDS-01 turns at ~5 Hz
STUDY_TX2_MS = 210.0  # the study: 10 predictions in 2.11 s on a Jetson TX2 (Max-P Denver)
STUDY_I7_MS = 111.0  # the study: 10 predictions in 1.11 s on a Dell i7 workstation
GOAL_PIPELINE_P99_US = 50.0  # preprocessing + inference, this x86 machine
GOAL_E2E_P99_US = 2000.0  # scan → cmd_vel through ROS 2, at 5 Hz and 200 Hz
# The per-scan figure the goal is about: preprocessing + onnxruntime, one thread.
PIPELINE_CASE = "pipeline_ort_1t"
# The whole decision path with the shipped settings, and its cost goal against that (issue 23).
CONTROLLER_CASE = "controller_step"
GOAL_CONTROLLER_RATIO = 1.5  # Controller.step p50 at most this many times the pipeline's

REFERENCES = {
    "scan_budget_ms": SCAN_BUDGET_MS,
    "study_tx2_ms_per_prediction": STUDY_TX2_MS,
    "study_i7_ms_per_prediction": STUDY_I7_MS,
    "goal_pipeline_p99_us": GOAL_PIPELINE_P99_US,
    "goal_end_to_end_p99_us": GOAL_E2E_P99_US,
    "goal_controller_p50_over_pipeline": GOAL_CONTROLLER_RATIO,
}


# Only the paths a scan takes get ratios against the budget and the study (not the timer or
# the parts such as serialisation and a publish call).
RATIO_PREFIXES = ("preprocess", "ort_", "pipeline_", "controller_", "e2e_")


def has_ratios(name: str) -> bool:
    return name.startswith(RATIO_PREFIXES)


def ratios(summary: dict[str, Any]) -> dict[str, float]:
    """p99 as a share of the 200 ms budget; how many times faster than the study, at p50."""
    return {
        "p99_share_of_budget": summary["p99_us"] / (SCAN_BUDGET_MS * 1e3),
        "tx2_over_p50": STUDY_TX2_MS * 1e3 / summary["p50_us"],
        "i7_over_p50": STUDY_I7_MS * 1e3 / summary["p50_us"],
    }


def add_ratios(cases: dict[str, dict[str, Any]]) -> None:
    for name, summary in cases.items():
        if has_ratios(name):
            summary["ratios"] = ratios(summary)


def goals(per_scan: dict[str, Any] | None, e2e: dict[str, Any] | None) -> dict[str, Any]:
    """Each goal with its measured figure and whether it is met (None: not measured)."""
    out: dict[str, Any] = {}
    pipe = (per_scan or {}).get("cases", {}).get(PIPELINE_CASE)
    out["pipeline_p99_le_50us"] = {
        "measured_us": pipe["p99_us"] if pipe else None,
        "met": None if pipe is None else pipe["p99_us"] <= GOAL_PIPELINE_P99_US,
    }
    quiet = (pipe or {}).get("unpreempted")
    out["pipeline_p99_not_preempted_le_50us"] = {
        "measured_us": quiet["p99_us"] if quiet else None,
        "met": None if quiet is None else quiet["p99_us"] <= GOAL_PIPELINE_P99_US,
    }
    out["controller_step_p50_le_1.5x_pipeline"] = controller_goal((per_scan or {}).get("cases", {}))
    for rate in ("5hz", "200hz"):
        s = (e2e or {}).get("cases", {}).get(f"e2e_{rate}")
        out[f"e2e_{rate}_p99_le_2ms"] = {
            "measured_us": s["p99_us"] if s else None,
            "met": None if s is None else s["p99_us"] <= GOAL_E2E_P99_US,
        }
    return out


def controller_goal(cases: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """``Controller.step``'s median (:data:`CONTROLLER_CASE`) against the bare policy step's
    (:data:`PIPELINE_CASE`, preprocess + onnxruntime), both from the same interleaved run."""
    pipe, ctrl = cases.get(PIPELINE_CASE), cases.get(CONTROLLER_CASE)
    if pipe is None or ctrl is None:
        return {"measured_ratio": None, "met": None}
    ratio = ctrl["p50_us"] / pipe["p50_us"]
    return {
        "measured_ratio": ratio,
        "controller_p50_us": ctrl["p50_us"],
        "pipeline_p50_us": pipe["p50_us"],
        "met": ratio <= GOAL_CONTROLLER_RATIO,
    }


def controller_line(cases: dict[str, dict[str, Any]]) -> str | None:
    """One line with the two medians side by side and their ratio (None: not both measured)."""
    g = controller_goal(cases)
    if g["met"] is None:
        return None
    return (
        f"{CONTROLLER_CASE} p50 {_fmt_us(g['controller_p50_us'])} µs vs {PIPELINE_CASE} p50 "
        f"{_fmt_us(g['pipeline_p50_us'])} µs: {g['measured_ratio']:.2f}× (goal ≤ "
        f"{GOAL_CONTROLLER_RATIO:g}×, {'met' if g['met'] else 'NOT met'})"
    )


def _fmt_us(x: float) -> str:
    return f"{x:,.1f}" if x < 1e4 else f"{x:,.0f}"


def _rows(cases: dict[str, dict[str, Any]]) -> Iterable[list[str]]:
    for name, s in cases.items():
        r = ratios(s) if has_ratios(name) else None
        yield [
            name,
            s["description"],
            str(s["n"]),
            *(_fmt_us(s[k]) for k in SUMMARY_KEYS),
            _fmt_us(s["unpreempted"]["p99_us"]) if "unpreempted" in s else "—",
            *(
                [
                    f"{100 * r['p99_share_of_budget']:.3f} %",
                    f"{r['tx2_over_p50']:,.0f}×",
                    f"{r['i7_over_p50']:,.0f}×",
                ]
                if r
                else ["—"] * 3
            ),
        ]


HEADER = [
    "case",
    "path",
    "n",
    "p50 µs",
    "p90 µs",
    "p99 µs",
    "max µs",
    "p99 µs not preempted",
    "p99 / 200 ms",
    "TX2 210 ms / p50",
    "i7 111 ms / p50",
]


def text_table(cases: dict[str, dict[str, Any]]) -> str:
    rows = [HEADER, *_rows(cases)]
    widths = [max(len(r[i]) for r in rows) for i in range(len(HEADER))]
    lines = []
    for k, row in enumerate(rows):
        cells = [
            c.ljust(w) if i < 2 else c.rjust(w)
            for i, (c, w) in enumerate(zip(row, widths, strict=True))
        ]
        lines.append("  ".join(cells))
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def markdown_table(cases: dict[str, dict[str, Any]]) -> str:
    align = ["---"] * 2 + ["---:"] * (len(HEADER) - 2)
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "|".join(align) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in _rows(cases)]
    return "\n".join(lines)


def _platform_lines(p: dict[str, Any]) -> list[str]:
    keys = [
        ("CPU", "cpu"),
        ("board", "board"),
        ("cores (usable)", None),
        ("architecture", "arch"),
        ("OS", "os"),
        ("kernel", "kernel"),
        ("Python", "python"),
        ("numpy", "numpy"),
        ("onnxruntime", "onnxruntime"),
        ("onnxruntime providers", "onnxruntime_providers"),
        ("PyTorch", "torch"),
        ("rclpy", "rclpy"),
        ("ROS distribution", "ros_distro"),
        ("load average at start / end", None),
    ]
    out = []
    for label, key in keys:
        if key is None and label.startswith("cores"):
            value: Any = f"{p['cores']} ({p['cores_usable']})"
        elif key is None:
            value = f"{p['load_average']} / {p.get('load_average_end', '?')}"
        else:
            value = p.get(key)
            if isinstance(value, list):
                value = ", ".join(value)
        if value is not None:
            out.append(f"- {label}: {value}")
    return out


def ramp_table(ramp: list[dict[str, Any]]) -> list[str]:
    """The rate ramp, one row per step, up to the first step that was not sustained."""
    lines = [
        "Rate ramp (each step for --ramp-duration seconds, a failed step tried once more; it "
        "stops at the first step not sustained):",
        "",
        "| asked Hz | try | published Hz | sent | dropped | driver stalls | p50 µs | p99 µs "
        "| sustained |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for step in ramp:
        p50 = _fmt_us(step["p50_us"]) if "p50_us" in step else "—"
        p99 = _fmt_us(step["p99_us"]) if "p99_us" in step else "—"
        lines.append(
            f"| {step['rate_hz']:g} | {step['attempt']} | {step['achieved_hz']:g} | "
            f"{step['sent']} | {step['dropped']} | {step['driver_stalls']} | {p50} | {p99} | "
            f"{'yes' if step['sustained'] else 'no'} |"
        )
    return lines


PROFILE_ROWS = {
    "take_us": "take (DDS read + deserialise)",
    "user_code_us": "user code in callbacks",
    "controller_step_us": "… of which Controller.step",
    "publish_us": "publish (serialise + DDS write)",
    "executor_us": "rclpy executor (wait set, dispatch)",
    "wait_idle_us": "waiting for work (idle)",
}


def profile_table(profile: dict[str, Any]) -> list[str]:
    """µs per scan in each part of the node and the driver under cProfile."""
    node, driver = profile["node_us_per_scan"], profile["driver_us_per_scan"]
    lines = [
        f"cProfile of both processes at {profile['rate_hz']:g} Hz for {profile['seconds']:g} s, "
        "µs per scan (cProfile inflates Python code several times, not the single C calls of "
        "take, publish and onnxruntime):",
        "",
        "| part | node | driver |",
        "|---|---:|---:|",
    ]
    for key, label in PROFILE_ROWS.items():
        if key in node or key in driver:
            cells = [f"{d[key]:,.0f}" if key in d else "—" for d in (node, driver)]
            lines.append(f"| {label} | {cells[0]} | {cells[1]} |")
    return lines


def _goal_line(name: str, g: dict[str, Any]) -> str:
    if g["met"] is None:
        return f"- {name}: not measured"
    verdict = "met" if g["met"] else "NOT met"
    if "measured_ratio" in g:
        return f"- {name}: {g['measured_ratio']:.2f}× — {verdict}"
    return f"- {name}: {_fmt_us(g['measured_us'])} µs — {verdict}"


def markdown(result: dict[str, Any]) -> str:
    """``bench.md``: platform, the tables, the goals, what was skipped and why."""
    lines = ["# aisra-bench", "", f"Run {result['created']} with `{result['command']}`.", ""]
    lines += ["## Platform", "", *_platform_lines(result["platform"]), ""]
    per_scan = result.get("per_scan")
    if per_scan:
        lines += [
            "## Per scan (batch 1, one process)",
            "",
            f"{per_scan['iterations']} timed scans per case after {per_scan['warmup']} warm-up "
            "scans; the cases take turns in blocks, so load from elsewhere falls on all alike. "
            f"onnxruntime providers: {', '.join(per_scan['providers'])}.",
            "",
            markdown_table(per_scan["cases"]),
            "",
            "Largest |Δ probability| against onnxruntime (1 thread): "
            + ", ".join(f"{k} {v:.1e}" for k, v in per_scan["parity_max_abs_diff"].items())
            + (" (agree)" if per_scan["parity_ok"] else " (DISAGREE)"),
            "",
            *(
                [
                    "During part 1 the timing thread was runnable but waiting for a CPU "
                    f"{100 * per_scan['runqueue_wait_share']:.1f} % of the time (other load).",
                    "",
                ]
                if per_scan.get("runqueue_wait_share") is not None
                else []
            ),
            f"Side by side, p50 relative to {PIPELINE_CASE}: "
            + ", ".join(f"{k} {v:.2f}×" for k, v in per_scan["p50_relative_to_pipeline"].items()),
            "",
            *([line, ""] if (line := controller_line(per_scan["cases"])) else []),
        ]
        for name, why in per_scan["skipped"].items():
            lines.append(f"- {name} skipped: {why}")
        if per_scan["skipped"]:
            lines.append("")
    e2e = result.get("end_to_end")
    lines += ["## End to end through ROS 2 (scan published → matching cmd_vel received)", ""]
    if e2e is None or "skipped" in (e2e or {}):
        lines += [f"Skipped: {(e2e or {}).get('skipped', 'run with --ros')}", ""]
    else:
        lines += [markdown_table(e2e["cases"]), ""]
        lines += [*ramp_table(e2e["ramp"]), ""]
        if e2e.get("profile"):
            lines += [*profile_table(e2e["profile"]), ""]
        for line in e2e.get("notes", []):
            lines.append(f"- {line}")
        lines.append("")
    lines += ["## Goals", ""]
    lines += [_goal_line(k, v) for k, v in result["goals"].items()]
    lines += [
        "",
        "p99 µs not preempted: the p99 of the samples during which the kernel did not switch "
        "the timing thread out (no involuntary context switch, getrusage), i.e. the cost when "
        "nothing else on the machine takes the CPU; a hypervisor's steal time stays in it. "
        "Ratios: p99 / 200 ms is the share of the LDS-01's 5 Hz scan period the path takes at "
        "p99; TX2 / p50 and i7 / p50 are how many times faster than the study's 210 ms (Jetson "
        "TX2) and 111 ms (i7) per prediction this path is at the median.",
        "",
    ]
    return "\n".join(lines)
