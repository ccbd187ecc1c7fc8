"""Part 1: one scan at a time (batch 1) through the shared preprocessing and each runtime.

Every path starts from the raw ranges an rclpy LaserScan holds and goes through
:meth:`aisra.policy.OnnxPolicy.preprocess`, so the only thing that changes between paths is the
runtime after it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aisra.errors import AisraError
from aisra.policy import OnnxPolicy
from aisra.settings import Settings
from benchmarks.latency.models import dense_chain_from_onnx, torch_available, torch_forward
from benchmarks.latency.report import PIPELINE_CASE
from benchmarks.latency.sched import thread_sched_times
from benchmarks.latency.timing import Case, run_interleaved, summaries
from harness.synthetic import FINE720, LDS01, as_message_ranges, room_ranges

POOL = 256  # distinct scans cycled through
PARITY_SCANS = 64
PARITY_TOLERANCE = 1e-5  # max |Δ probability| between runtimes, float32
# controller_step_clearance: the sweep of aisra.clearance on, at the travel
# docs/reference/simulator.md measures
SWEEP = {"clearance_distance": 0.1}  # m


@dataclass
class PerScanConfig:
    model_dir: Path
    iterations: int = 10_000
    warmup: int = 500
    providers: Sequence[str] | None = None
    seed: int = 0
    # Models with memory to time beside the MLP (benchmarks.latency.temporal): {name: dir}.
    temporal_models: dict[str, Path] | None = None
    # The controller's, for the controller_step cases (aisra-bench's --params-file and options).
    settings: Settings | None = None


def _controller_cases(
    policy: OnnxPolicy, pool: list, settings: Settings | None = None
) -> list[Case] | str:
    """The full decision path ``aisra.control.Controller.step`` with ``settings`` (the
    defaults when None), and the same with the clearance sweep on (:data:`SWEEP` on top), or
    why it is not timed."""
    try:
        from aisra.control import Controller
    except ImportError as e:
        return f"aisra.control cannot be imported ({e})"
    chosen = settings or Settings()
    controller = Controller(policy, chosen)
    swept = Controller(policy, chosen.with_values(SWEEP))
    (travel,) = SWEEP.values()
    return [
        Case(
            "controller_step",
            "Controller.step (preprocess + onnxruntime 1 thread + decision)",
            lambda r: controller.step(r, LDS01),
            pool,
        ),
        Case(
            "controller_step_clearance",
            f"Controller.step with the clearance sweep ({travel} m)",
            lambda r: swept.step(r, LDS01),
            pool,
        ),
    ]


def _parity(
    reference: np.ndarray, other: Callable[[np.ndarray], np.ndarray], x: np.ndarray
) -> float:
    return float(np.abs(np.asarray(other(x), dtype=np.float64) - reference).max())


def run_per_scan(
    cfg: PerScanConfig, progress: Callable[[int], None] | None = None
) -> dict[str, Any]:
    """Time every path; return ``{"cases": {name: summary}, "parity": …, "skipped": …}``."""
    providers = list(cfg.providers) if cfg.providers else None
    one = OnnxPolicy(cfg.model_dir, providers=providers, intra_op_threads=1)
    default = OnnxPolicy(cfg.model_dir, providers=providers, intra_op_threads=0)
    if one.meta.beams != LDS01.count:
        raise AisraError(
            f"the benchmark's scans have {LDS01.count} beams but the model takes {one.meta.beams}",
            cfg.model_dir,
        )
    raw360 = room_ranges(LDS01, POOL, seed=cfg.seed)
    raw720 = room_ranges(FINE720, POOL, seed=cfg.seed + 1)
    scans360 = as_message_ranges(raw360)
    scans720 = as_message_ranges(raw720)
    pre360 = [one.preprocess(r, LDS01).ranges for r in scans360]
    g360, g720 = LDS01, FINE720

    cases = [
        Case("timer", "timer + call overhead (empty call)", lambda r: None, scans360),
        Case(
            "preprocess", "preprocess_scan, 360 beams", lambda r: one.preprocess(r, g360), scans360
        ),
        Case(
            "preprocess_720",
            "preprocess_scan, 720 → 360 beams",
            lambda r: one.preprocess(r, g720),
            scans720,
        ),
        Case("ort_1t", "onnxruntime alone, 1 thread", one.predict_proba, pre360),
        Case(
            "pipeline_ort_1t",
            "preprocess + onnxruntime, 1 thread",
            lambda r: one.predict_scan(r, g360),
            scans360,
        ),
        Case(
            "pipeline_ort_default",
            "preprocess + onnxruntime, default threads",
            lambda r: default.predict_scan(r, g360),
            scans360,
        ),
        Case(
            "pipeline_720_ort_1t",
            "preprocess 720 → 360 + onnxruntime, 1 thread",
            lambda r: one.predict_scan(r, g720),
            scans720,
        ),
    ]
    skipped: dict[str, str] = {}
    parity: dict[str, float] = {}
    batch = np.stack(pre360[:PARITY_SCANS])
    reference = one.predict_proba(batch).astype(np.float64)
    parity["ort_default"] = _parity(reference, default.predict_proba, batch)

    try:
        chain = dense_chain_from_onnx(cfg.model_dir)
    except (AisraError, ImportError) as e:
        skipped["pipeline_numpy"] = skipped["pipeline_torch"] = f"no weights to read: {e}"
        chain = None
    if chain is not None:
        parity["numpy"] = _parity(reference, chain.forward, batch)
        cases.append(
            Case(
                "pipeline_numpy",
                "preprocess + numpy forward",
                lambda r: chain.forward(one.preprocess(r, g360).ranges[None, :]),
                scans360,
            )
        )
        if not torch_available():
            skipped["pipeline_torch"] = "PyTorch is not installed"
        else:
            try:
                forward = torch_forward(chain)
            except AisraError as e:
                skipped["pipeline_torch"] = str(e)
            else:
                parity["torch"] = _parity(reference, forward, batch)
                cases.append(
                    Case(
                        "pipeline_torch",
                        "preprocess + PyTorch eager",
                        lambda r: forward(one.preprocess(r, g360).ranges),
                        scans360,
                    )
                )
    controller = _controller_cases(one, scans360, cfg.settings)
    if isinstance(controller, str):
        skipped["controller_step"] = skipped["controller_step_clearance"] = controller
    else:
        cases += controller
        from benchmarks.latency.markers import CASE as MARKERS_CASE
        from benchmarks.latency.markers import marker_cases

        markers = marker_cases(one, scans360, cfg.settings)
        if isinstance(markers, str):
            skipped[MARKERS_CASE] = markers
        else:
            cases += markers

    if cfg.temporal_models:
        from benchmarks.latency.temporal import temporal_cases

        cases += temporal_cases(cfg.temporal_models, scans360)
        from benchmarks.latency.adapt import adapt_cases

        cases += adapt_cases(cfg.temporal_models, scans360, cfg.model_dir)

    before, t0 = thread_sched_times(), time.monotonic_ns()
    samples = run_interleaved(cases, cfg.iterations, cfg.warmup, progress=progress)
    after, wall_ns = thread_sched_times(), time.monotonic_ns() - t0
    summary = summaries(cases, samples)
    base = summary[PIPELINE_CASE]["p50_us"]
    return {
        "iterations": cfg.iterations,
        "warmup": cfg.warmup,
        "providers": one.providers,
        "scan_geometries": {"lds01": _geometry(g360), "fine720": _geometry(g720)},
        "cases": summary,
        # Measured side by side (interleaved), so these hold on a loaded machine too.
        "p50_relative_to_pipeline": {
            k: v["p50_us"] / base for k, v in summary.items() if k != "timer"
        },
        "parity_max_abs_diff": parity,
        # How loaded the machine was: the share of the run the timing thread was runnable but
        # had to wait for a CPU (None where the kernel does not say).
        "runqueue_wait_share": (
            None if before is None or after is None else (after.wait_ns - before.wait_ns) / wall_ns
        ),
        "parity_ok": all(v <= PARITY_TOLERANCE for v in parity.values()),
        # the controller_step cases' settings that differ from the defaults
        "controller_settings": (cfg.settings or Settings()).changed(),
        "skipped": skipped,
    }


def _geometry(g: Any) -> dict[str, float | int]:
    return {
        "count": g.count,
        "angle_min": g.angle_min,
        "angle_increment": g.angle_increment,
        "range_min": g.range_min,
        "range_max": g.range_max,
    }
