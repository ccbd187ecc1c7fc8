"""The MLP's training parameters: one check per parameter, for every place that takes them.

``aisra-train``'s options (:func:`hidden_arg` and :func:`check_params`), the grid files
(``training.grid``) and ``MLPClassifier.fit`` all check a parameter through
:func:`check_param`, so a value is accepted or refused, with the same words, everywhere.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from training.nets import INITS

OPTIMIZERS = ("adam", "rmsprop", "sgd")

# Each checked parameter and what it takes (the words of the error messages).
PARAM_RULES: dict[str, str] = {
    "epochs": "positive integers",
    "batch_size": "positive integers",
    "init": ", ".join(INITS),
    "optimizer": ", ".join(OPTIMIZERS),
    "learning_rate": "positive numbers or null",
    "hidden": "layer sizes such as [184, 184] or '184,184'",
    "class_weight": "null or 'balanced'",
    "patience": "positive integers or null",
    "validation_fraction": "numbers in [0, 1)",
}


def is_positive_int(v: Any) -> bool:
    """An integer (Python or numpy, not a bool) greater than 0."""
    return isinstance(v, int | np.integer) and not isinstance(v, bool) and bool(v > 0)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float | np.number) and not isinstance(v, bool) and math.isfinite(v)


def parse_hidden(v: Any) -> tuple[int, ...]:
    """Layer sizes from ``"184,184"`` or ``[184, 184]``; raise ``ValueError`` otherwise."""
    sizes: Any = v
    if isinstance(v, str):
        try:
            sizes = [int(s) for s in v.split(",") if s.strip()]
        except ValueError:
            sizes = None
    if isinstance(sizes, list | tuple) and sizes and all(is_positive_int(h) for h in sizes):
        return tuple(int(h) for h in sizes)
    raise ValueError(f"hidden takes {PARAM_RULES['hidden']}, got {v!r}")


def _ok(key: str, v: Any) -> bool:
    if key in ("epochs", "batch_size"):
        return is_positive_int(v)
    if key == "patience":
        return v is None or is_positive_int(v)
    if key == "init":
        return v in INITS
    if key == "optimizer":
        return v in OPTIMIZERS
    if key == "class_weight":
        return v in (None, "balanced")
    if key == "learning_rate":
        return v is None or (_is_number(v) and v > 0)
    if key == "validation_fraction":
        return _is_number(v) and 0 <= v < 1
    raise KeyError(key)


def check_param(key: str, v: Any) -> Any:
    """``v`` checked as parameter ``key`` and normalised; ``ValueError`` names what it takes.

    ``hidden`` becomes a tuple of ints and a learning rate a float.
    """
    if key == "hidden":
        return parse_hidden(v)
    if not _ok(key, v):
        raise ValueError(f"{key} takes {PARAM_RULES[key]}, got {v!r}")
    if key == "learning_rate" and v is not None:
        return float(v)
    return v


def check_params(params: Mapping[str, Any]) -> dict[str, Any]:
    """Every parameter of :data:`PARAM_RULES` in ``params`` checked; the others passed on."""
    return {k: check_param(k, v) if k in PARAM_RULES else v for k, v in params.items()}


def hidden_arg(text: str) -> list[int]:
    """argparse ``type=`` for ``--hidden``: layer sizes such as ``184,184``."""
    try:
        return list(parse_hidden(text))
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


__all__ = [
    "OPTIMIZERS",
    "PARAM_RULES",
    "check_param",
    "check_params",
    "hidden_arg",
    "is_positive_int",
    "parse_hidden",
]
