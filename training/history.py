"""The scan-history model: the study's MLP over the current scan and the ``window`` previous ones.

``features="stack"`` feeds ``[s(n), s(n−1), …, s(n−K)]``; ``"diff"`` feeds
``[s(n), s(n) − s(n−1), …, s(n) − s(n−K)]`` (K = ``window``, ``s`` the scaled scan). At the start
of a segment (:mod:`training.temporal`) the missing previous scans are the first scan repeated
(so the differences are zero), which is what the exported step graph's reset does too.

:class:`SequenceMLP` with ``window=0`` is the plain memoryless MLP (``aisra-train --model mlp``)
taking the same ``[ranges…, recording, t]`` rows, so the three kinds share one pipeline.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from training.estimator import STUDY_HIDDEN, MLPClassifier
from training.temporal import DEFAULT_RESET_GAP, augment_rows, segment_starts, split_meta
from training.temporal_params import check_temporal


def history_windows(
    ranges: npt.NDArray[np.float64], starts: npt.NDArray[np.bool_], window: int
) -> npt.NDArray[np.float64]:
    """``(n, window, beams)``: the previous ``window`` scans of each row, newest first, within its
    segment (before a segment's first row: that first row repeated)."""
    n, beams = ranges.shape
    out = np.empty((n, window, beams), dtype=np.float64)
    idx = np.arange(n)
    first = np.maximum.accumulate(np.where(starts, idx, 0))
    for k in range(1, window + 1):
        out[:, k - 1] = ranges[np.maximum(idx - k, first)]
    return out


def history_features(
    ranges: npt.NDArray[np.float64], previous: npt.NDArray[np.float64], features: str
) -> npt.NDArray[np.float64]:
    """The MLP's input from the current scans ``(n, beams)`` and their windows."""
    if features == "diff":
        previous = ranges[:, None, :] - previous
    return np.concatenate([ranges, previous.reshape(len(ranges), -1)], axis=1)


class SequenceMLP(MLPClassifier):
    """The study's MLP over the scan history (``window`` 0: the scan alone). Rows are
    ``[ranges…, recording, t]``; the MLP parameters are :class:`MLPClassifier`'s."""

    def __init__(
        self,
        hidden: Sequence[int] = STUDY_HIDDEN,
        init: str = "glorot_uniform",
        optimizer: str = "adam",
        learning_rate: float | None = None,
        batch_size: int = 64,
        epochs: int = 200,
        class_weight: str | dict[Any, float] | None = None,
        patience: int | None = None,
        validation_fraction: float = 0.0,
        seed: int = 0,
        n_threads: int | None = 1,
        verbose: bool = False,
        window: int = 2,
        features: str = "stack",
        reset_gap: float = DEFAULT_RESET_GAP,
        augment: str | None = None,
        class_names: Sequence[str] | None = None,
    ) -> None:
        super().__init__(
            hidden=hidden,
            init=init,
            optimizer=optimizer,
            learning_rate=learning_rate,
            batch_size=batch_size,
            epochs=epochs,
            class_weight=class_weight,
            patience=patience,
            validation_fraction=validation_fraction,
            seed=seed,
            n_threads=n_threads,
            verbose=verbose,
        )
        self.window = window
        self.features = features
        self.reset_gap = reset_gap
        self.augment = augment
        self.class_names = class_names

    def expand(self, X: Any) -> npt.NDArray[np.float32]:
        """The MLP's input rows for ``[ranges…, recording, t]`` rows."""
        ranges, rec, t = split_meta(X)
        if not self.window:
            return ranges.astype(np.float32)
        starts = segment_starts(rec, t, float(self.reset_gap))
        prev = history_windows(ranges, starts, int(self.window))
        return history_features(ranges, prev, self.features).astype(np.float32)

    def fit(self, X: Any, y: Any, groups: Any = None) -> SequenceMLP:
        """``groups``: each row's time block, for a validation slice of whole blocks (not with
        ``augment``, whose added rows have no block); ``aisra-train`` passes none yet."""
        if groups is not None and self.augment not in (None, "none"):
            raise ValueError("SequenceMLP.fit takes groups only without augment")
        if self.window != 0:
            check_temporal("window", self.window)
        check_temporal("features", self.features)
        check_temporal("reset_gap", self.reset_gap)
        X, y = augment_rows(np.asarray(X, dtype=np.float64), np.asarray(y), self.augment,
                            self.class_names)  # fmt: skip
        self.beams_ = X.shape[1] - 2
        super().fit(self.expand(X), y, groups)
        return self

    def predict_proba(self, X: Any) -> npt.NDArray[np.float64]:
        return super().predict_proba(self.expand(X))


__all__ = ["SequenceMLP", "history_features", "history_windows"]
