"""The cost of learning from corrections (docs/reference/node.md, "Learning from corrections"), for
the 400-unit ESN (the reservoir state is the features) and the MLP (its last hidden layer):

- ``rls_update_<name>``: :meth:`aisra.rls.RLS.update` alone (O(features²)), on features the model
  gave for the benchmark's scans, targets cycling through the classes (λ 0.999, α 1, no cap);
- ``controller_<name>_unadapted``: ``Controller.step`` through :class:`AdaptivePolicy` with the
  exported readout (learning on, nobody correcting yet);
- ``controller_<name>_adapted``: ``Controller.step`` once the readout is adapted: the command's
  latency with learning on (the node learns after publishing, so the update is not in it);
- ``controller_<name>_learning``: ``Controller.step`` and then the update, the whole callback.

Learning off is the plain :class:`OnnxPolicy`: ``controller_esn400`` and ``controller_step``
(the MLP), timed in the same interleaved run.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from aisra.adaptive_policy import AdaptivePolicy, adaptable
from aisra.artifact import read_meta
from aisra.control import Controller
from benchmarks.latency.temporal import GOAL_ESN_UNITS
from benchmarks.latency.timing import Case
from harness.synthetic import LDS01

ESN = f"esn{GOAL_ESN_UNITS}"
# name → the plain (learning off) case it is compared with
PLAIN = {ESN: f"controller_{ESN}", "mlp": "controller_step"}
# The command's median with learning on at most this much above the plain policy's.
GOAL_RATIO = 1.10


def _cases(name: str, model_dir: Path, pool: list) -> list[Case]:
    feat = AdaptivePolicy(model_dir, intra_op_threads=1, forgetting=0.999, alpha=1.0)
    warm = Controller(feat)
    samples = []
    n_classes = len(feat.classes)
    for i, r in enumerate(itertools.islice(itertools.cycle(pool), 256)):
        warm.step(r, LDS01, i * 0.2)
        if feat.features is not None:
            target = np.zeros(n_classes)
            target[i % n_classes] = feat.target
            samples.append((feat.features, target))

    def update(sample: Any, rls: Any = feat.rls) -> Any:
        return rls.update(sample[0], sample[1])

    units = feat.rls.inputs - 1
    cases = [Case(f"rls_update_{name}", f"RLS update, {name} ({units} features)", update, samples)]
    for suffix, adapted, learn in (
        ("unadapted", False, False),
        ("adapted", True, False),
        ("learning", True, True),
    ):
        policy = AdaptivePolicy(model_dir, intra_op_threads=1, forgetting=0.999, alpha=1.0)
        controller = Controller(policy)
        if adapted:
            controller.step(pool[0], LDS01, 0.0)
            policy.learn(0)  # adapted: the graph is fed the learned readout from here on
        clock = itertools.count(1)

        def step(
            r: Any, c: Controller = controller, p: Any = policy, t: Any = clock, lr: bool = learn
        ) -> Any:
            d = c.step(r, LDS01, next(t) * 0.2)
            if lr and p.features is not None:
                p.learn(next(t) % len(p.classes))
            return d

        what = {
            "unadapted": "learning on, exported readout",
            "adapted": "readout adapted",
            "learning": "readout adapted, then the RLS update",
        }[suffix]
        cases.append(
            Case(f"controller_{name}_{suffix}", f"Controller.step, {name}, {what}", step, pool)
        )
    return cases


def adapt_cases(model_dirs: dict[str, Path], pool: list, mlp_dir: Path | None = None) -> list[Case]:
    """The cases for the ESN of ``model_dirs`` and the MLP ``mlp_dir`` (when adaptable)."""
    cases = []
    if (esn := model_dirs.get(ESN)) is not None:
        cases += _cases(ESN, esn, pool)
    if mlp_dir is not None and adaptable(read_meta(mlp_dir)):
        cases += _cases("mlp", mlp_dir, pool)
    return cases


def adapt_goal(cases: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Each model's command median with learning on (unadapted, adapted) against learning off,
    and the update's median and p99; ``measured_ratio`` is the largest of the ratios."""
    out: dict[str, Any] = {"goal_ratio": GOAL_RATIO}
    met = []
    for name, plain in PLAIN.items():
        off = cases.get(plain)
        if off is None or f"controller_{name}_adapted" not in cases:
            continue
        for suffix in ("unadapted", "adapted"):
            ratio = cases[f"controller_{name}_{suffix}"]["p50_us"] / off["p50_us"]
            out[f"{name}_{suffix}_ratio"] = ratio
            met.append(ratio <= GOAL_RATIO)
        upd = cases[f"rls_update_{name}"]
        out[f"{name}_update_p50_us"], out[f"{name}_update_p99_us"] = upd["p50_us"], upd["p99_us"]
    ratios = [v for k, v in out.items() if k.endswith("_ratio") and k != "goal_ratio"]
    out["measured_ratio"] = max(ratios) if ratios else None  # the worst, for bench.md
    out["met"] = all(met) if met else None
    return out


__all__ = ["adapt_cases", "adapt_goal"]
