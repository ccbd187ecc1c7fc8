"""The cost of learning from corrections with a 400-unit ESN (docs/node.md, "Learning from
corrections"): one RLS update of the readout (O(units²)), and the command's path with the
readout adapted (numpy readout after onnxruntime's features) next to the exported one's.

- ``rls_update_esn400``: :meth:`aisra.rls.RLS.update` alone, on features the model gave for the
  benchmark's scans, targets cycling through the classes (λ 0.999, α 1, no drift cap);
- ``controller_esn400_adapted``: ``Controller.step`` once the readout is adapted: the command's
  latency with learning on (the node learns after publishing, so the update is not in it);
- ``controller_esn400_learning``: ``Controller.step`` and then the update, the whole callback.

Compare with ``controller_esn400`` (the exported readout; learning off).
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from aisra.control import Controller
from aisra.readout import AdaptivePolicy
from benchmarks.latency.temporal import GOAL_ESN_UNITS
from benchmarks.latency.timing import Case
from harness.synthetic import LDS01

NAME = f"esn{GOAL_ESN_UNITS}"
# The command's median with the adapted readout at most this much above the exported one's.
GOAL_RATIO = 1.10


def adapt_cases(model_dirs: dict[str, Path], pool: list) -> list[Case]:
    model_dir = model_dirs.get(NAME)
    if model_dir is None:
        return []
    cases = []
    # Features for the update alone: the model's own states on the pool's scans.
    feat = AdaptivePolicy(model_dir, intra_op_threads=1, forgetting=0.999, alpha=1.0)
    warm = Controller(feat)
    samples = []
    n_classes = len(feat.classes)
    for i, r in enumerate(itertools.islice(itertools.cycle(pool), 256)):
        warm.step(r, LDS01, i * 0.2)
        if feat.features is not None:
            target = np.zeros(n_classes)
            target[i % n_classes] = feat.temperature
            samples.append((feat.features.copy(), target))

    def update(sample: Any, rls: Any = feat.rls) -> Any:
        return rls.update(sample[0], sample[1])

    cases.append(Case(f"rls_update_{NAME}", f"RLS update, {NAME} readout", update, samples))

    for suffix, learn in (("adapted", False), ("learning", True)):
        policy = AdaptivePolicy(model_dir, intra_op_threads=1, forgetting=0.999, alpha=1.0)
        controller = Controller(policy)
        controller.step(pool[0], LDS01, 0.0)
        policy.learn(0)  # adapted: the numpy readout gives the probabilities from here on
        clock = itertools.count(1)

        def step(
            r: Any, c: Controller = controller, p: Any = policy, t: Any = clock, lr: bool = learn
        ) -> Any:
            d = c.step(r, LDS01, next(t) * 0.2)
            if lr and p.features is not None:
                p.learn(next(t) % len(p.classes))
            return d

        what = "then the RLS update" if learn else "readout adapted (numpy)"
        cases.append(
            Case(f"controller_{NAME}_{suffix}", f"Controller.step, {NAME}, {what}", step, pool)
        )
    return cases


def adapt_goal(cases: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The adapted readout's command median against the exported one's (must not grow)."""
    off = cases.get(f"controller_{NAME}")
    on = cases.get(f"controller_{NAME}_adapted")
    if off is None or on is None:
        return {"measured_ratio": None, "met": None}
    ratio = on["p50_us"] / off["p50_us"]
    return {"measured_ratio": ratio, "goal_ratio": GOAL_RATIO, "met": ratio <= GOAL_RATIO}


__all__ = ["adapt_cases", "adapt_goal"]
