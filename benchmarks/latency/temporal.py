"""Per-scan cost of the models with memory: ``Controller.step`` with a history model and ESNs.

The models are fitted on synthetic room scans with arbitrary labels (their accuracy does not
matter here, only their cost) and exported with :mod:`training.temporal_export`, exactly the
graphs ``aisra-train --model history|esn`` writes: the 360-184-184-3 MLP over the scan and its
two predecessors, and reservoirs of 200, 400 and 1,000 units over the scan pooled to 36 sectors.
Each case runs the whole decision path, the state carried from scan to scan, stamps 0.2 s apart.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from aisra.control import Controller
from aisra.policy import OnnxPolicy
from aisra.scan import RANGE_MAX, preprocess_scan
from benchmarks.latency.timing import Case
from harness.synthetic import LDS01, room_ranges

ESN_UNITS = (200, 400, 1000)
GOAL_ESN_UNITS = 400
GOAL_RATIO = 2.0  # the ESN's Controller.step median at most 2x the MLP's


def build_temporal_models(out_dir: Path, seed: int = 0) -> dict[str, Path]:
    """``{case name: model dir}`` for the history model and each ESN size."""
    from training.models import model_pipeline
    from training.temporal import with_meta
    from training.temporal_export import export_step_artifact

    beams = LDS01.count
    rng = np.random.default_rng(seed)
    raw = room_ranges(LDS01, 300, seed=seed)
    x = np.stack(
        [preprocess_scan(r, LDS01, beams=beams, invalid_value=RANGE_MAX).ranges for r in raw]
    )
    y = np.asarray(["forward", "left", "right"])[rng.integers(0, 3, len(x))]
    X = with_meta(x, np.zeros(len(x)), np.arange(len(x)) * 0.2)
    out: dict[str, Path] = {}
    specs: list[tuple[str, str, dict[str, Any]]] = [
        ("history", "history", {"hidden": (184, 184), "epochs": 1, "window": 2, "patience": None}),
        *((f"esn{u}", "esn", {"units": u, "pool": 36, "washout": 0}) for u in ESN_UNITS),
    ]
    for name, kind, params in specs:
        pipe = model_pipeline(kind, params | {"seed": seed}).fit(X, y)
        est = pipe["mlp"]
        export_step_artifact(
            kind,
            est,
            out_dir / name,
            classes=[str(c) for c in est.classes_],
            beams=beams,
            scaler=pipe["scale"].scaler_,
            invalid_value=RANGE_MAX,
            training={"benchmark": True, "labels": "random"},
        )
        out[name] = out_dir / name
    return out


DESCRIPTIONS = {
    "history": "Controller.step, history MLP (scan + 2 previous, 184-184)",
    **{f"esn{u}": f"Controller.step, ESN {u} units (36 sectors)" for u in ESN_UNITS},
}


def temporal_cases(model_dirs: dict[str, Path], pool: list) -> list[Case]:
    """One ``controller_<name>`` case per model, one onnxruntime thread as the MLP's case."""
    cases = []
    for name, model_dir in model_dirs.items():
        controller = Controller(OnnxPolicy(model_dir, intra_op_threads=1))
        clock = itertools.count()

        def step(r: Any, c: Controller = controller, t: Any = clock) -> Any:
            return c.step(r, LDS01, next(t) * 0.2)

        cases.append(Case(f"controller_{name}", DESCRIPTIONS[name], step, pool))
    return cases


def esn_goal(cases: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The ESN (400 units) ``Controller.step`` median against 2x the MLP's."""
    mlp = cases.get("controller_step")
    esn = cases.get(f"controller_esn{GOAL_ESN_UNITS}")
    if mlp is None or esn is None:
        return {"measured_ratio": None, "met": None}
    ratio = esn["p50_us"] / mlp["p50_us"]
    return {"measured_ratio": ratio, "met": ratio <= GOAL_RATIO}


__all__ = ["ESN_UNITS", "build_temporal_models", "esn_goal", "temporal_cases"]
