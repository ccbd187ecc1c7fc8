"""Train/test splits: stratified shuffle, or whole contiguous time blocks."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import numpy.typing as npt
from sklearn.model_selection import StratifiedGroupKFold, StratifiedShuffleSplit

from aisra.errors import AisraError

SplitKind = Literal["stratified", "blocks"]
SPLIT_KINDS: tuple[SplitKind, ...] = ("stratified", "blocks")


def _check_counts(y: npt.NDArray[np.str_], need: int, why: str) -> None:
    names, counts = np.unique(y, return_counts=True)
    few = [f"{n} ({c})" for n, c in zip(names, counts, strict=True) if c < need]
    if few:
        raise AisraError(
            f"{why} needs at least {need} scans of each class; too few: {', '.join(few)} "
            "(leave classes out with --classes, or record more)"
        )


def stratified_split(y: npt.NDArray[np.str_], test_size: float, seed: int) -> npt.NDArray[np.bool_]:
    """``True`` for test rows: scikit-learn's ``StratifiedShuffleSplit``, one split."""
    _check_counts(y, 2, "a stratified split")
    n_classes = len(np.unique(y))
    n_test = math.ceil(test_size * len(y))
    if n_test < n_classes or len(y) - n_test < n_classes:
        raise AisraError(
            f"a stratified split of {len(y)} scans with --test-size {test_size} leaves "
            f"{n_test} test and {len(y) - n_test} train scans for {n_classes} classes; "
            "both sides need one scan of each class"
        )
    splitter = StratifiedShuffleSplit(n_splits=1, test_size=test_size, random_state=seed)
    try:
        _, test = next(splitter.split(np.zeros(len(y)), y))
    except ValueError as e:
        raise AisraError(f"cannot split: {e}") from None
    is_test = np.zeros(len(y), dtype=bool)
    is_test[test] = True
    return is_test


def block_split(
    y: npt.NDArray[np.str_], blocks: npt.NDArray[np.int64], test_size: float, seed: int
) -> npt.NDArray[np.bool_]:
    """``True`` for test rows, keeping each time block whole on one side.

    One fold of scikit-learn's ``StratifiedGroupKFold`` with ``round(1 / test_size)`` folds: the
    test side is about ``test_size`` of the data, with class proportions kept as far as whole
    blocks allow.
    """
    n_splits = max(2, round(1.0 / test_size))
    n_blocks = len(np.unique(blocks))
    if n_blocks < n_splits:
        raise AisraError(
            f"a block split with --test-size {test_size} needs at least {n_splits} time blocks, "
            f"the data have {n_blocks} (use a shorter --block-seconds)"
        )
    splitter = StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    _, test = next(splitter.split(np.zeros(len(y)), y, groups=blocks))
    is_test = np.zeros(len(y), dtype=bool)
    is_test[test] = True
    return is_test


def block_ids(
    stamps: npt.NDArray[np.int64], start_ns: int, block_seconds: float
) -> npt.NDArray[np.int64]:
    """Index of the contiguous ``block_seconds`` window of each stamp, counted from ``start_ns``."""
    block_ns = round(block_seconds * 1e9)
    return ((stamps - start_ns) // block_ns).astype(np.int64)
