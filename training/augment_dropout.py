"""``aisra-train --augment dropout``: training scans with the invalid returns of a real laser.

A model trained on the simulator's nearly clean scans reads a missing return as open space, and a
real low-cost laser loses half its returns in contiguous, persistent sectors (issue 17,
docs/reference/simulator.md "Laser profiles"). This augmentation adds, for every training row,
``copies`` copies whose returns are lost where masks drawn from a laser profile's sensor model say
so (:func:`data_tools.masks.draw_masks`, the simulator's own implementation: dead sectors and the
latent field, contiguous in bearing and persistent from row to row). A lost return is replaced by
what preprocessing gives an invalid return: the dataset's ``invalid_value`` (by default the
scan's ``range_max``). Labels are unchanged. Only training rows are augmented (the test split is
never touched), and the same seed gives the same masks.

The masks are drawn for the dataset's canonical grid (beam ``i`` at ``i·360/beams`` degrees,
0 straight ahead), as one run over the rows in their order, so consecutive scans of a recording
get masks that persist as the real laser's do.

``--masks LIB`` draws them from a mask library instead (:mod:`data_tools.mask_library`, the
masks of real recordings): runs of consecutive real masks, resampled to the dataset's beams.

Cross-validation, grid search and the temporal models (:func:`dropout_sequences`,
:class:`DropoutPipeline`): the pipeline's ``fit`` adds the masked copies to the rows it is fitted
on, so in ``cv`` and ``grid`` only each fold's training part is masked and its held-out part
never. Rows there carry their recording and time (:mod:`training.temporal`); every segment (a
run of one recording without a reset gap) gets one persistent mask sequence, drawn afresh per
segment, and each masked copy is a recording of its own, so a temporal model sees a laser whose
holes persist along the sequence, as the real one's do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt
from sklearn.pipeline import Pipeline

from aisra.errors import AisraError
from aisra.scan import RANGE_MAX, InvalidValue, canonical_angles
from data_tools.mask_library import MaskLibrary, load_library
from data_tools.masks import DropoutModel, DropoutProcess, load_model
from training.temporal import (
    DEFAULT_RESET_GAP,
    segment_ids,
    segment_starts,
    split_meta,
    with_meta,
)

BoolArray = npt.NDArray[np.bool_]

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


DROPOUT_OFFSET = 2_000_000.0  # recording code offset of each masked copy (mirror: 1e6)


@dataclass(frozen=True)
class DropoutAugment:
    """What ``--augment dropout`` draws: the profile's model (or a mask library), the seed and
    copies per row; ``fill`` is the dataset's invalid value (set where the dataset is known)."""

    model: DropoutModel | None
    profile: str = DEFAULT_DROPOUT_PROFILE
    seed: int = 0
    copies: int = 1
    library: MaskLibrary | None = None
    fill: float | None = None

    @classmethod
    def from_profile(cls, spec: str, seed: int = 0, copies: int = 1) -> DropoutAugment:
        if copies < 1:
            raise AisraError(f"--dropout-copies must be at least 1, got {copies}")
        return cls(load_model(spec), str(spec), int(seed), int(copies))

    @classmethod
    def from_library(cls, path: str, seed: int = 0, copies: int = 1) -> DropoutAugment:
        """Masks drawn from the mask library ``path`` (``aisra-extract masks``)."""
        if copies < 1:
            raise AisraError(f"--dropout-copies must be at least 1, got {copies}")
        lib = load_library(path)
        if len(lib) == 0:
            raise AisraError("the mask library holds no scans", path)
        return cls(None, str(path), int(seed), int(copies), library=lib)

    @property
    def source(self) -> str:
        return "masks" if self.library is not None else "profile"

    def draw(self, lengths: list[int], beams: int, rng: np.random.Generator) -> BoolArray:
        """Masks ``(sum(lengths), beams)``: one persistent run per entry of ``lengths``."""
        n = int(sum(lengths))
        if self.library is not None:
            parts = [self.library.draw(k, beams, rng) for k in lengths if k > 0]
        else:
            assert self.model is not None
            proc = DropoutProcess(self.model, canonical_angles(beams))
            parts = []
            for k in lengths:
                proc.reset()
                parts.append(proc.draw_many(k, rng))
        return np.concatenate(parts) if parts else np.zeros((n, beams), dtype=bool)

    def info(self, masks: BoolArray, fill: float, rows: int) -> dict[str, Any]:
        """What the report records of one augmentation."""
        return {
            "source": self.source,
            ("masks" if self.library is not None else "profile"): self.profile,
            "model": None if self.model is None else self.model.name,
            "seed": self.seed,
            "copies": self.copies,
            "invalid_value": fill,
            "rows_added": int(rows),
            "invalid_share": round(float(masks.mean()), 4) if masks.size else 0.0,
        }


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


def with_fill(aug: DropoutAugment | None, ds: Any) -> DropoutAugment | None:
    """``aug`` with ``fill`` set to the dataset ``ds``'s invalid value (None stays None)."""
    if aug is None:
        return None
    return replace(aug, fill=invalid_fill(ds.invalid_value, ds.report, ds.x))


def dropout_summary(aug: DropoutAugment) -> dict[str, Any]:
    """The settings of ``aug`` for a JSON report."""
    return {
        "source": aug.source,
        ("masks" if aug.library is not None else "profile"): aug.profile,
        "seed": aug.seed,
        "copies": aug.copies,
    }


def dropout_rows(
    x: npt.NDArray[Any], y: npt.NDArray[Any], aug: DropoutAugment, fill: float
) -> tuple[npt.NDArray[Any], npt.NDArray[Any], dict[str, Any]]:
    """``x, y`` followed by ``aug.copies`` masked copies (labels unchanged), and a summary."""
    x = np.asarray(x)
    n, beams = x.shape
    masks = aug.draw([n * aug.copies], beams, np.random.default_rng(aug.seed))
    copies = np.repeat(x[None], aug.copies, axis=0).reshape(n * aug.copies, beams)
    copies[masks] = fill
    info = aug.info(masks, fill, n * aug.copies)
    return np.vstack([x, copies]), np.concatenate([y] * (aug.copies + 1)), info


def dropout_sequences(
    X: npt.NDArray[Any],
    y: npt.NDArray[Any],
    aug: DropoutAugment,
    reset_gap: float = DEFAULT_RESET_GAP,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[Any], dict[str, Any]]:
    """``[ranges…, recording, t]`` rows followed by ``aug.copies`` masked copies: one
    persistent mask sequence per segment (:func:`training.temporal.segment_starts`), each copy
    a recording of its own (code + ``DROPOUT_OFFSET`` · copy), labels unchanged."""
    if aug.fill is None:
        raise ValueError("DropoutAugment.fill (the dataset's invalid value) is not set")
    ranges, rec, t = split_meta(X)
    n, beams = ranges.shape
    if n == 0:
        return np.asarray(X, dtype=np.float64), y, aug.info(np.zeros((0, beams), bool), aug.fill, 0)
    starts = segment_starts(rec, t, reset_gap)
    lengths = np.bincount(segment_ids(starts)).tolist()
    rng = np.random.default_rng(aug.seed)
    parts, all_masks = [np.asarray(X, dtype=np.float64)], []
    for c in range(aug.copies):
        masks = aug.draw(lengths, beams, rng)
        masked = np.where(masks, aug.fill, ranges)
        parts.append(with_meta(masked, rec + DROPOUT_OFFSET * (c + 1), t))
        all_masks.append(masks)
    info = aug.info(np.concatenate(all_masks), aug.fill, n * aug.copies)
    return np.vstack(parts), np.concatenate([y] * (aug.copies + 1)), info


class DropoutPipeline(Pipeline):
    """A :class:`~sklearn.pipeline.Pipeline` whose ``fit`` first adds ``dropout``'s masked
    copies of the rows it is given (:func:`dropout_sequences`); prediction is untouched. So
    cross-validation and grid search mask each fold's training part only."""

    def __init__(
        self,
        steps: list[tuple[str, Any]],
        *,
        dropout: DropoutAugment | None = None,
        reset_gap: float = DEFAULT_RESET_GAP,
        transform_input: Any = None,
        memory: Any = None,
        verbose: bool = False,
    ) -> None:
        super().__init__(steps, transform_input=transform_input, memory=memory, verbose=verbose)
        self.dropout = dropout
        self.reset_gap = reset_gap

    def fit(self, X: Any, y: Any = None, **params: Any) -> DropoutPipeline:
        if self.dropout is not None:
            X, y, self.dropout_info_ = dropout_sequences(
                np.asarray(X), np.asarray(y), self.dropout, self.reset_gap
            )
        super().fit(X, y, **params)
        return self


__all__ = [
    "AUGMENT_PARTS",
    "DEFAULT_DROPOUT_PROFILE",
    "DROPOUT_OFFSET",
    "DropoutAugment",
    "DropoutPipeline",
    "dropout_rows",
    "dropout_sequences",
    "dropout_summary",
    "invalid_fill",
    "parse_augment",
    "with_fill",
]
