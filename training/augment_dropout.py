"""``aisra-train --augment dropout``: training scans with the invalid returns of a real laser.

A model trained on the simulator's nearly clean scans reads a missing return as open space, and a
real low-cost laser loses half its returns in contiguous, persistent sectors (issue 17,
docs/sim.md "Laser profiles"). This augmentation adds, for every training row, ``copies`` copies
whose returns are lost where masks drawn from a laser profile's sensor model say so
(:func:`data_tools.masks.draw_masks`, the simulator's own implementation: dead sectors and the
latent field, contiguous in bearing and persistent from row to row). A lost return is replaced by
what preprocessing gives an invalid return: the dataset's ``invalid_value`` (by default the
scan's ``range_max``). Labels are unchanged. Only training rows are augmented (the test split is
never touched), and the same seed gives the same masks.

The masks are drawn for the dataset's canonical grid (beam ``i`` at ``i·360/beams`` degrees,
0 straight ahead), as one run over the rows in their order, so consecutive scans of a recording
get masks that persist as the real laser's do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.errors import AisraError
from aisra.scan import RANGE_MAX, InvalidValue
from data_tools.masks import DropoutModel, draw_masks, load_model

AUGMENT_PARTS = ("mirror", "dropout")
DEFAULT_DROPOUT_PROFILE = "lds01"


def parse_augment(text: str) -> tuple[str, ...]:
    """``"none"``, ``"mirror"``, ``"dropout"`` or ``"mirror,dropout"`` as a tuple of parts."""
    parts = [p.strip() for p in str(text).split(",") if p.strip()]
    if parts in ([], ["none"]):
        return ()
    bad = [p for p in parts if p not in AUGMENT_PARTS]
    if bad:
        raise ValueError(
            f"--augment takes none or a comma list of {', '.join(AUGMENT_PARTS)}, got {bad[0]!r}"
        )
    return tuple(p for p in AUGMENT_PARTS if p in parts)


@dataclass(frozen=True)
class DropoutAugment:
    """What ``--augment dropout`` draws: the profile's model, the seed and copies per row."""

    model: DropoutModel
    profile: str = DEFAULT_DROPOUT_PROFILE
    seed: int = 0
    copies: int = 1

    @classmethod
    def from_profile(cls, spec: str, seed: int = 0, copies: int = 1) -> DropoutAugment:
        if copies < 1:
            raise AisraError(f"--dropout-copies must be at least 1, got {copies}")
        return cls(load_model(spec), str(spec), int(seed), int(copies))


def invalid_fill(invalid_value: InvalidValue, report: dict[str, Any] | None, x: Any) -> float:
    """The value preprocessing gave an invalid return in this dataset: ``invalid_value`` when it
    is a number; for ``range_max``, the range_max of the dataset's scan geometry (the largest when
    there are several), else the largest value in the table."""
    if invalid_value != RANGE_MAX:
        v = float(invalid_value)
        if not math.isfinite(v):
            raise AisraError(f"the dataset's invalid_value must be finite, got {invalid_value!r}")
        return v
    geoms = (report or {}).get("geometry") or []
    maxes = [float(g["range_max"]) for g in geoms if isinstance(g, dict) and "range_max" in g]
    if maxes:
        return max(maxes)
    return float(np.nanmax(np.asarray(x, dtype=np.float64)))


def dropout_rows(
    x: npt.NDArray[Any], y: npt.NDArray[Any], aug: DropoutAugment, fill: float
) -> tuple[npt.NDArray[Any], npt.NDArray[Any], dict[str, Any]]:
    """``x, y`` followed by ``aug.copies`` masked copies (labels unchanged), and a summary."""
    x = np.asarray(x)
    n, beams = x.shape
    masks = draw_masks(aug.model, n * aug.copies, beams=beams, seed=aug.seed)
    copies = np.repeat(x[None], aug.copies, axis=0).reshape(n * aug.copies, beams)
    copies[masks] = fill
    info = {
        "profile": aug.profile,
        "model": aug.model.name,
        "seed": aug.seed,
        "copies": aug.copies,
        "invalid_value": fill,
        "rows_added": int(n * aug.copies),
        "invalid_share": round(float(masks.mean()), 4) if masks.size else 0.0,
    }
    return np.vstack([x, copies]), np.concatenate([y] * (aug.copies + 1)), info


__all__ = [
    "AUGMENT_PARTS",
    "DEFAULT_DROPOUT_PROFILE",
    "DropoutAugment",
    "dropout_rows",
    "invalid_fill",
    "parse_augment",
]
