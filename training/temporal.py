"""Time order for the temporal models: sequences, resets, mirroring, decision-point metrics.

The dataset keeps each scan's ``bag`` and ``stamp_ns``. Every estimator of :mod:`training.models`
takes a feature matrix whose last :data:`N_META` columns say where a row sits in time:
``[range_0 … range_{B-1}, recording, t]`` with ``recording`` an integer code of the bag and ``t``
the stamp in seconds from the bag's first scan. Rows are in time order within a recording
(:func:`sequence_rows` sorts them). A *segment* is a run of rows of one recording with no gap
longer than ``reset_gap`` seconds between neighbours (and time never going back): a temporal
model's state starts afresh at each segment's first row. A dropped scan or two (0.2–0.4 s at
5 Hz) stay inside a segment; a held-out block of a cross-validation fold does not.

Decision points (:func:`decision_masks`) are the rows whose label differs from the previous row's
in the same segment (a change of command), and the rows within ±2 rows of one. The persistence
baseline predicts each row's label as its predecessor's in the segment (the first row of a
segment has no predecessor and is left out of the baseline's count).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from sklearn.metrics import accuracy_score, f1_score, log_loss

from aisra.labels import CLASS_NAMES

N_META = 2  # trailing columns: recording code, time in seconds
DEFAULT_RESET_GAP = 1.0  # s: a longer gap between two scans starts a new segment
NEAR_DECISION = 2  # rows either side of a change that count as "near a decision"
MIRROR_OFFSET = 1_000_000.0  # recording code offset of the mirrored copies

MIRRORED_CLASS: dict[str, str] = {
    "forward": "forward",
    "backward": "backward",
    "stop": "stop",
    "left": "right",
    "right": "left",
    "forward_left": "forward_right",
    "forward_right": "forward_left",
    "backward_left": "backward_right",
    "backward_right": "backward_left",
}
assert set(MIRRORED_CLASS) == set(CLASS_NAMES)


def split_meta(
    X: npt.ArrayLike,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``(ranges, recording, t)`` from a matrix with the :data:`N_META` trailing columns."""
    a = np.asarray(X, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] <= N_META:
        raise ValueError(
            f"a temporal model takes [ranges…, recording, t] rows; got shape {a.shape}"
        )
    return a[:, :-N_META], a[:, -2], a[:, -1]


def with_meta(
    ranges: npt.ArrayLike, recording: npt.ArrayLike, t: npt.ArrayLike
) -> npt.NDArray[np.float64]:
    r = np.asarray(ranges, dtype=np.float64)
    return np.column_stack([r, np.asarray(recording, np.float64), np.asarray(t, np.float64)])


def segment_starts(
    recording: npt.NDArray[np.float64], t: npt.NDArray[np.float64], reset_gap: float
) -> npt.NDArray[np.bool_]:
    """True at each row that starts a segment (the state is reset before it)."""
    n = len(t)
    starts = np.ones(n, dtype=bool)
    if n > 1:
        dt = np.diff(t)
        starts[1:] = (recording[1:] != recording[:-1]) | (dt > reset_gap) | (dt < 0)
    return starts


def segment_ids(starts: npt.NDArray[np.bool_]) -> npt.NDArray[np.int64]:
    return np.cumsum(starts).astype(np.int64) - 1


def steps_since_start(starts: npt.NDArray[np.bool_]) -> npt.NDArray[np.int64]:
    """0 at a segment's first row, 1 at the next, …"""
    idx = np.arange(len(starts))
    first = np.maximum.accumulate(np.where(starts, idx, 0))
    return (idx - first).astype(np.int64)


def sequence_rows(ds: Any, mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.intp]:
    """The dataset rows of ``mask`` in time order within each recording (by bag, then stamp)."""
    rows = np.flatnonzero(mask)
    order = np.lexsort((ds.stamps_ns[rows], ds.recordings[rows]))
    return rows[order]


def dataset_matrix(ds: Any, rows: npt.NDArray[np.intp]) -> npt.NDArray[np.float64]:
    """``[ranges…, recording, t]`` for the dataset rows ``rows`` (see the module docstring)."""
    rec = ds.recordings[rows]
    stamps = ds.stamps_ns[rows]
    first = np.zeros(len(rows), dtype=np.int64)
    for r in np.unique(rec):
        first[rec == r] = ds.stamps_ns[ds.recordings == r].min()
    t = (stamps - first).astype(np.float64) * 1e-9
    return with_meta(ds.x[rows], rec, t)


# -- mirroring ------------------------------------------------------------------------------


def mirror_beams(beams: int) -> npt.NDArray[np.intp]:
    """Beam index map of a mirror about the forward axis (beam i at i·360/beams degrees)."""
    return (-np.arange(beams)) % beams


def mirror_codes(class_names: Sequence[str]) -> npt.NDArray[np.int64]:
    """For label codes indexing ``class_names``: the code of each class's mirror image.

    A class whose mirror image is not among ``class_names`` maps to itself (and those rows are
    not mirrored by :func:`mirror_rows`).
    """
    index = {c: i for i, c in enumerate(class_names)}
    return np.array(
        [index.get(MIRRORED_CLASS.get(c, c), i) for i, c in enumerate(class_names)],
        dtype=np.int64,
    )


def mirror_rows(
    X: npt.NDArray[np.float64], y: npt.NDArray[Any], class_names: Sequence[str] | None
) -> tuple[npt.NDArray[np.float64], npt.NDArray[Any]]:
    """``X, y`` followed by their mirror images: ranges mirrored, classes mirrored, each
    recording's mirrored copy a recording of its own (so whole sequences are mirrored).

    ``y`` holds codes into ``class_names`` (the dataset's classes) or the class names themselves.
    """
    ranges, rec, t = split_meta(X)
    mapped, ok = mirrored_labels(np.asarray(y), class_names)
    m = with_meta(ranges[:, mirror_beams(ranges.shape[1])], rec + MIRROR_OFFSET, t)
    return np.vstack([X, m[ok]]), np.concatenate([y, mapped[ok]])


def mirrored_labels(
    y: npt.NDArray[Any], class_names: Sequence[str] | None
) -> tuple[npt.NDArray[Any], npt.NDArray[np.bool_]]:
    """Each label's mirror image, and whether it can be used: a row whose mirrored class is not
    among the model's classes (``class_names``; all classes for name labels) is not mirrored."""
    if y.dtype.kind in "US":
        names = [str(c) for c in y]
        mapped = np.array([MIRRORED_CLASS.get(c, c) for c in names]).astype(y.dtype)
        return mapped, np.ones(len(y), dtype=bool)
    if class_names is None:
        raise ValueError("mirroring integer labels needs class_names")
    codes = mirror_codes(class_names)
    names = list(class_names)
    usable = np.array([MIRRORED_CLASS.get(c, c) in names for c in names], dtype=bool)
    yi = y.astype(np.int64)
    return codes[yi].astype(y.dtype), usable[yi]


def mirror_plain(
    x: npt.NDArray[Any], y: npt.NDArray[np.int64], class_names: Sequence[str]
) -> tuple[npt.NDArray[Any], npt.NDArray[np.int64]]:
    """Rows without time columns (the MLP's final fit) followed by their mirror images."""
    mapped, ok = mirrored_labels(np.asarray(y), class_names)
    m = x[ok][:, mirror_beams(x.shape[1])]
    return np.vstack([x, m]), np.concatenate([y, mapped[ok]])


AUGMENTS = ("none", "mirror")


def augment_rows(
    X: npt.NDArray[np.float64],
    y: npt.NDArray[Any],
    augment: str | None,
    class_names: Sequence[str] | None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[Any]]:
    if augment in (None, "none"):
        return X, y
    if augment == "mirror":
        return mirror_rows(X, y, class_names)
    raise ValueError(f"augment takes {', '.join(AUGMENTS)}, got {augment!r}")


# -- decision points and the persistence baseline ---------------------------------------------


def decision_masks(
    y: npt.NDArray[Any], starts: npt.NDArray[np.bool_], near: int = NEAR_DECISION
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """``(has_previous, change, near_change)`` masks over the rows.

    ``change``: the label differs from the previous row's in the same segment. ``near_change``:
    within ``±near`` rows of a change, in the same segment.
    """
    n = len(y)
    has_prev = ~starts
    change = np.zeros(n, dtype=bool)
    if n > 1:
        change[1:] = (y[1:] != y[:-1]) & has_prev[1:]
    seg = segment_ids(starts)
    near_mask = change.copy()
    for k in range(1, near + 1):
        # row i is near a change at i+k or i-k (same segment)
        near_mask[:-k] |= change[k:] & (seg[:-k] == seg[k:])
        near_mask[k:] |= change[:-k] & (seg[k:] == seg[:-k])
    return has_prev, change, near_mask


def _acc_f1(y: npt.NDArray[Any], p: npt.NDArray[Any], labels: npt.NDArray[Any]) -> list[float]:
    if len(y) == 0:
        return [float("nan"), float("nan")]
    return [
        float(accuracy_score(y, p)),
        float(f1_score(y, p, labels=labels, average="macro", zero_division=0)),
    ]


def sequence_metrics(
    y: npt.NDArray[Any],
    pred: npt.NDArray[Any],
    starts: npt.NDArray[np.bool_],
    labels: npt.NDArray[Any],
) -> dict[str, float]:
    """Accuracy and macro-F1 overall, at decision points and near them; the persistence
    baseline on the same rows; and the share of rows that are decision points."""
    has_prev, change, near = decision_masks(y, starts)
    prev = np.roll(y, 1)
    out: dict[str, float] = {}
    out["accuracy"], out["macro_f1"] = _acc_f1(y, pred, labels)
    out["decision_accuracy"], out["decision_macro_f1"] = _acc_f1(y[change], pred[change], labels)
    out["near_decision_accuracy"], out["near_decision_macro_f1"] = _acc_f1(
        y[near], pred[near], labels
    )
    out["persistence_accuracy"], out["persistence_macro_f1"] = _acc_f1(
        y[has_prev], prev[has_prev], labels
    )
    # Persistence is wrong at every change by construction; at near-change rows it is not.
    pn = near & has_prev
    out["persistence_near_decision_accuracy"], out["persistence_near_decision_macro_f1"] = _acc_f1(
        y[pn], prev[pn], labels
    )
    out["decision_share"] = float(change.mean()) if len(y) else float("nan")
    return out


def report_metrics(
    X: npt.NDArray[np.float64],
    y: npt.NDArray[Any],
    pred: npt.NDArray[Any],
    labels: npt.NDArray[Any],
    reset_gap: float = DEFAULT_RESET_GAP,
) -> dict[str, float]:
    _, rec, t = split_meta(X)
    return sequence_metrics(
        np.asarray(y), np.asarray(pred), segment_starts(rec, t, reset_gap), labels
    )


SCORE_KEYS = (
    "accuracy",
    "macro_f1",
    "loss",
    "decision_accuracy",
    "decision_macro_f1",
    "near_decision_accuracy",
    "near_decision_macro_f1",
    "persistence_accuracy",
    "persistence_macro_f1",
    "persistence_near_decision_accuracy",
    "decision_share",
)


def make_scorer(reset_gap: float = DEFAULT_RESET_GAP) -> Callable[..., dict[str, float]]:
    """A scikit-learn multi-metric scorer (``scoring=``): one prediction, every key of
    :data:`SCORE_KEYS` (``loss`` as the negative log-loss, as scikit-learn scores losses)."""

    def score(estimator: Any, X: Any, y: Any) -> dict[str, float]:
        proba = estimator.predict_proba(X)
        classes = estimator.classes_
        pred = classes[proba.argmax(axis=1)]
        labels = np.union1d(classes, np.asarray(y))  # a test class the fold did not train on
        m = report_metrics(np.asarray(X), np.asarray(y), pred, labels, reset_gap)
        full = np.zeros((len(proba), len(labels)))
        full[:, np.searchsorted(labels, classes)] = proba
        m["loss"] = -float(log_loss(y, np.clip(full, 1e-15, 1.0), labels=labels))
        return {k: m[k] for k in SCORE_KEYS}

    return score


__all__ = [
    "AUGMENTS",
    "DEFAULT_RESET_GAP",
    "MIRRORED_CLASS",
    "N_META",
    "SCORE_KEYS",
    "augment_rows",
    "dataset_matrix",
    "decision_masks",
    "make_scorer",
    "mirror_beams",
    "mirror_codes",
    "mirror_plain",
    "mirror_rows",
    "mirrored_labels",
    "report_metrics",
    "segment_starts",
    "sequence_metrics",
    "sequence_rows",
    "split_meta",
    "steps_since_start",
    "with_meta",
]
