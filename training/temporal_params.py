"""The temporal models' parameters (ESN and history): one check each, as :mod:`training.params`
does for the MLP's, for the options, the grid files and the estimators."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from training.params import is_positive_int

TEMPORAL_RULES: dict[str, str] = {
    "units": "positive integers",
    "leak": "numbers in (0, 1]",
    "spectral_radius": "positive numbers",
    "input_scaling": "positive numbers",
    "bias_scaling": "numbers ≥ 0",
    "density": "numbers in (0, 1]",
    "ridge": "numbers ≥ 0",
    "washout": "integers ≥ 0",
    "pool": "positive integers or null (no pooling)",
    "noise": "numbers ≥ 0",
    "reset_gap": "positive numbers (seconds)",
    "window": "positive integers",
    "features": "stack or diff",
    "augment": "none or mirror",
}
HISTORY_FEATURES = ("stack", "diff")


def _num(v: Any) -> bool:
    return isinstance(v, int | float | np.number) and not isinstance(v, bool) and math.isfinite(v)


def _ok(key: str, v: Any) -> bool:
    if key in ("units", "window"):
        return is_positive_int(v)
    if key == "washout":
        return isinstance(v, int | np.integer) and not isinstance(v, bool) and bool(v >= 0)
    if key == "pool":
        return v is None or is_positive_int(v)
    if key in ("leak", "density"):
        return _num(v) and bool(0 < v <= 1)
    if key in ("spectral_radius", "input_scaling", "reset_gap"):
        return _num(v) and bool(v > 0)
    if key in ("bias_scaling", "ridge", "noise"):
        return _num(v) and bool(v >= 0)
    if key == "features":
        return v in HISTORY_FEATURES
    if key == "augment":
        return v in (None, "none", "mirror")
    raise KeyError(key)


def check_temporal(key: str, v: Any) -> Any:
    """``v`` checked as ``key``; ``ValueError`` names what the parameter takes."""
    if not _ok(key, v):
        raise ValueError(f"{key} takes {TEMPORAL_RULES[key]}, got {v!r}")
    return None if key == "augment" and v == "none" else v


__all__ = ["HISTORY_FEATURES", "TEMPORAL_RULES", "check_temporal"]
