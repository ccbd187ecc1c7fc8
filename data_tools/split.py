"""Train/test splits: stratified shuffle, or whole contiguous time blocks."""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from sklearn.model_selection import StratifiedGroupKFold, StratifiedShuffleSplit

from aisra.errors import AisraError

SplitKind = Literal["stratified", "blocks"]
SPLIT_KINDS: tuple[SplitKind, ...] = ("stratified", "blocks")


@dataclass
class SplitResult:
    """A train/test split and what it had to do about classes too rare to split."""

    is_test: npt.NDArray[np.bool_]
    train_only: dict[str, int] = field(default_factory=dict)  # class → scans, all in train
    notes: list[str] = field(default_factory=list)  # one line each, the tool's own words

    def report(self, kind: SplitKind) -> dict[str, Any]:
        return {"kind": kind, "train_only_classes": self.train_only, "notes": self.notes}


def _counts(y: npt.NDArray[np.str_]) -> dict[str, int]:
    names, counts = np.unique(y, return_counts=True)
    return {str(n): int(c) for n, c in zip(names, counts, strict=True)}


def _listing(counts: dict[str, int]) -> str:
    return ", ".join(f"{n} ({c})" for n, c in counts.items())


def _train_only_note(train_only: dict[str, int], why: str) -> str:
    return (
        f"kept in train only ({why}, so they cannot be tested): {_listing(train_only)}; "
        "the test scores do not cover them"
    )


@contextlib.contextmanager
def _sklearn_warnings(notes: list[str], explain: Callable[[], str | None]) -> Iterator[None]:
    """Catch scikit-learn's warnings; add one line in the tool's words if any was raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    if caught:
        own = explain()
        if own is None:
            first = str(caught[0].message).strip().splitlines()
            own = f"scikit-learn: {first[0] if first else caught[0].category.__name__}"
        notes.append(own)


def _sizes(n: int, test_size: float) -> tuple[int, int]:
    """(test, train) scans of a ``StratifiedShuffleSplit`` of ``n`` scans."""
    n_test = math.ceil(test_size * n)
    return n_test, n - n_test


def stratified_split(y: npt.NDArray[np.str_], test_size: float, seed: int) -> SplitResult:
    """scikit-learn's ``StratifiedShuffleSplit``, one split.

    A class too rare to appear on both sides (a single scan, or too few for a tiny dataset to give
    every class a test scan) is kept whole in train and reported; the rest is split. Only a
    dataset in which no class can be split at all is an error.
    """
    counts = _counts(y)
    train_only = {n: c for n, c in counts.items() if c < 2}
    rest = {n: c for n, c in counts.items() if c >= 2}
    # A tiny dataset: StratifiedShuffleSplit needs one test and one train scan per class.
    while rest:
        n_test, n_train = _sizes(sum(rest.values()), test_size)
        if n_test >= len(rest) and n_train >= len(rest):
            break
        rarest = min(rest, key=lambda k: (rest[k], k))
        train_only[rarest] = rest.pop(rarest)
    if not rest:
        raise AisraError(
            f"no stratified split is possible: {len(y)} scan(s), {_listing(counts)}; a test split "
            f"with --test-size {test_size} needs a class with enough scans for both sides "
            "(record more, or leave classes out with --classes)"
        )
    train_only = {n: train_only[n] for n in counts if n in train_only}  # stable order
    notes = []
    if train_only:
        single = all(c == 1 for c in train_only.values())
        notes.append(_train_only_note(train_only, "one scan each" if single else "too few scans"))
    part = np.flatnonzero(np.isin(y, list(rest)))
    splitter = StratifiedShuffleSplit(n_splits=1, test_size=test_size, random_state=seed)
    try:
        with _sklearn_warnings(notes, lambda: None):
            _, test = next(splitter.split(np.zeros(len(part)), y[part]))
    except ValueError as e:
        raise AisraError(f"cannot split: {e}") from None
    is_test = np.zeros(len(y), dtype=bool)
    is_test[part[test]] = True
    return SplitResult(is_test, train_only, notes)


def block_split(
    y: npt.NDArray[np.str_], blocks: npt.NDArray[np.int64], test_size: float, seed: int
) -> SplitResult:
    """Test rows keeping each time block whole on one side.

    One fold of scikit-learn's ``StratifiedGroupKFold`` with ``round(1 / test_size)`` folds: the
    test side is about ``test_size`` of the data, with class proportions kept as far as whole
    blocks allow. The blocks of a class seen in a single block go to train (that class cannot be
    on both sides), as long as enough blocks remain for the folds.
    """
    n_splits = max(2, round(1.0 / test_size))
    n_blocks = len(np.unique(blocks))
    if n_blocks < n_splits:
        raise AisraError(
            f"a block split with --test-size {test_size} needs at least {n_splits} time blocks, "
            f"the data have {n_blocks} (use a shorter --block-seconds)"
        )
    counts = _counts(y)
    pairs = np.unique(np.stack([np.unique(y, return_inverse=True)[1], blocks]), axis=1)
    names = np.unique(y)
    blocks_per_class = np.bincount(pairs[0], minlength=len(names))
    single = [str(names[k]) for k in np.flatnonzero(blocks_per_class == 1)]
    pinned = np.unique(blocks[np.isin(y, single)])
    notes: list[str] = []
    train_only: dict[str, int] = {}
    if single and n_blocks - len(pinned) >= n_splits:
        train_only = {n: counts[n] for n in single}
        notes.append(
            _train_only_note(train_only, "each in a single time block")
            + f" ({len(pinned)} block(s) with all their scans)"
        )
        part = np.flatnonzero(~np.isin(blocks, pinned))
    else:
        if single:
            notes.append(
                f"{', '.join(single)} each sit(s) in a single time block, and too few blocks are "
                "left to keep them in train: such a class is on one side only"
            )
        part = np.arange(len(y))
    yp, bp = y[part], blocks[part]

    def explain() -> str | None:
        few = {n: c for n, c in _counts(yp).items() if c < n_splits}
        if not few:
            return None
        return (
            f"the block split has {n_splits} folds, more than the scans of {_listing(few)}: "
            "the test share of such a class is whatever its blocks give"
        )

    splitter = StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    with _sklearn_warnings(notes, explain):
        _, test = next(splitter.split(np.zeros(len(part)), yp, groups=bp))
    is_test = np.zeros(len(y), dtype=bool)
    is_test[part[test]] = True
    return SplitResult(is_test, train_only, notes)


def block_ids(
    stamps: npt.NDArray[np.int64], start_ns: int, block_seconds: float
) -> npt.NDArray[np.int64]:
    """Index of the contiguous ``block_seconds`` window of each stamp, counted from ``start_ns``."""
    block_ns = round(block_seconds * 1e9)
    return ((stamps - start_ns) // block_ns).astype(np.int64)
