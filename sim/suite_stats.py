"""The suite's statistics: means with 95 % confidence intervals, rates, and paired comparisons.

- A mean over runs gets Student's t interval (``mean ± t₀.₉₇₅,ₙ₋₁ · s / √n``).
- A rate (success: runs with no intervention) gets the Wilson score interval.
- A ratio pooled over runs (collisions per km, metres between interventions) gets a percentile
  bootstrap over runs (seeded, 2,000 resamples).
- Two drivers are compared on the runs they drove from the same starts (same world, same seed):
  the mean of the paired differences with its t interval, and the Wilcoxon signed-rank p-value.
  The verdict follows the interval: when it excludes 0, the driver on the better side of the
  metric is better; otherwise neither is shown to be.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

Z95 = 1.959963984540054


def _t975(dof: int) -> float:
    from scipy.stats import t

    return float(t.ppf(0.975, dof))


def mean_ci(values: Sequence[float]) -> dict[str, Any]:
    """``{"mean", "lo", "hi", "n"}``: the mean and its 95 % t interval (``None`` when n < 2)."""
    v = np.asarray([x for x in values if x is not None], dtype=np.float64)
    n = int(v.size)
    if n == 0:
        return {"mean": None, "lo": None, "hi": None, "n": 0}
    m = float(v.mean())
    if n < 2:
        return {"mean": m, "lo": None, "hi": None, "n": n}
    half = _t975(n - 1) * float(v.std(ddof=1)) / math.sqrt(n)
    return {"mean": m, "lo": m - half, "hi": m + half, "n": n}


def wilson(successes: int, n: int) -> dict[str, Any]:
    """A rate and its 95 % Wilson score interval."""
    if n == 0:
        return {"mean": None, "lo": None, "hi": None, "n": 0}
    p = successes / n
    z2 = Z95 * Z95
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = Z95 * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return {"mean": p, "lo": max(0.0, centre - half), "hi": min(1.0, centre + half), "n": n}


def pooled_ratio_ci(
    numerators: Sequence[float],
    denominators: Sequence[float],
    scale: float = 1.0,
    seed: int = 0,
    resamples: int = 2000,
) -> dict[str, Any]:
    """``scale · Σ num / Σ den`` with a percentile bootstrap interval over runs.

    ``None`` where the denominator sums to 0 (no kilometre driven; no intervention at all).
    """
    num = np.asarray(numerators, dtype=np.float64)
    den = np.asarray(denominators, dtype=np.float64)
    n = int(num.size)
    if n == 0 or den.sum() <= 0:
        return {"mean": None, "lo": None, "hi": None, "n": n}
    point = scale * float(num.sum() / den.sum())
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(resamples, n))
    d = den[idx].sum(axis=1)
    ok = d > 0
    ratios = scale * num[idx].sum(axis=1)[ok] / d[ok]
    if ratios.size < 2:
        return {"mean": point, "lo": None, "hi": None, "n": n}
    lo, hi = np.percentile(ratios, [2.5, 97.5])
    return {"mean": point, "lo": float(lo), "hi": float(hi), "n": n}


def paired(a: Sequence[float], b: Sequence[float], higher_is_better: bool) -> dict[str, Any]:
    """Compare ``a`` with ``b`` run by run (the same starts): the mean of ``a − b``, its 95 %
    t interval, the Wilcoxon signed-rank p-value and the verdict ``"a"``, ``"b"`` or ``"tie"``
    (no difference shown at 95 %)."""
    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    if x.shape != y.shape:
        raise ValueError("paired samples must have the same length")
    d = x - y
    n = int(d.size)
    out: dict[str, Any] = {"n": n, "mean_diff": None, "lo": None, "hi": None, "p_wilcoxon": None}
    if n == 0:
        out["better"] = "tie"
        return out
    m = float(d.mean())
    out["mean_diff"] = m
    if n >= 2:
        sd = float(d.std(ddof=1))
        half = _t975(n - 1) * sd / math.sqrt(n)
        out["lo"], out["hi"] = m - half, m + half
    if np.all(d == 0):
        out["p_wilcoxon"] = 1.0
    elif n >= 2:
        from scipy.stats import wilcoxon

        out["p_wilcoxon"] = float(wilcoxon(d, zero_method="wilcox").pvalue)
    lo, hi = out["lo"], out["hi"]
    if lo is None or hi is None:
        verdict = "tie"
    elif lo > 0:
        verdict = "a" if higher_is_better else "b"
    elif hi < 0:
        verdict = "b" if higher_is_better else "a"
    else:
        verdict = "tie"
    out["better"] = verdict
    return out


__all__ = ["mean_ci", "paired", "pooled_ratio_ci", "wilson"]
