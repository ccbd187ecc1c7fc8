"""k-fold cross-validation of the scaler + MLP pipeline on the dataset's train split."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from sklearn.model_selection import (
    BaseCrossValidator,
    StratifiedGroupKFold,
    StratifiedKFold,
    cross_validate,
)

from aisra.errors import AisraError
from training.augment_dropout import DropoutAugment, dropout_summary, with_fill
from training.dataset import Dataset, require_train_test
from training.models import model_pipeline
from training.parallel import joblib_progress
from training.temporal import (
    DEFAULT_RESET_GAP,
    SCORE_KEYS,
    dataset_matrix,
    make_scorer,
    sequence_rows,
)

SCORING = {"accuracy": "accuracy", "macro_f1": "f1_macro", "loss": "neg_log_loss"}


def check_folds(
    y: npt.NDArray[np.int64],
    classes: list[str],
    folds: int,
    groups: npt.NDArray[np.int64] | None,
    where: str,
) -> None:
    """Raise a clear error when the rows cannot be split into ``folds`` stratified folds."""
    if folds < 2:
        raise AisraError(f"--folds must be at least 2, got {folds}")
    counts = np.bincount(y, minlength=len(classes))
    for c, n in zip(classes, counts, strict=True):
        if 0 < n < folds:
            hint = (
                f"use --folds {n} or fewer"
                if n >= 2
                else "it cannot be cross-validated; record more of it or drop it"
            )
            raise AisraError(
                f"class {c!r} has {n} sample(s) in the {where} split, fewer than the {folds} "
                f"folds; {hint}"
            )
    if groups is not None:
        n_groups = len(np.unique(groups))
        if n_groups < folds:
            raise AisraError(
                f"the {where} split has {n_groups} time block(s), fewer than the {folds} folds; "
                f"use --folds {n_groups} or fewer, or drop --groups blocks"
            )


def splitter(folds: int, seed: int, grouped: bool) -> BaseCrossValidator:
    if grouped:
        return StratifiedGroupKFold(n_splits=folds, shuffle=True, random_state=seed)
    return StratifiedKFold(n_splits=folds, shuffle=True, random_state=seed)


def train_groups(ds: Dataset, grouped: bool) -> npt.NDArray[np.int64] | None:
    if not grouped:
        return None
    if ds.groups is None:
        raise AisraError("has no integer 'block' column for --groups blocks", ds.path)
    return ds.groups[ds.train]


def run_cv(
    ds: Dataset,
    params: dict[str, Any],
    folds: int = 10,
    grouped: bool = False,
    seed: int = 0,
    progress: bool = True,
    kind: str = "mlp",
    dropout: DropoutAugment | None = None,
) -> dict[str, Any]:
    """Cross-validate on the train split (the test split stays unseen); per fold and mean ± std.

    The rows go in time order with their recording and time (:mod:`training.temporal`), so every
    kind sees sequences and every fold reports decision-point metrics and the persistence
    baseline beside accuracy and macro-F1. ``dropout`` (``--augment dropout``) masks each
    fold's training part only (:class:`training.augment_dropout.DropoutPipeline`).
    """
    require_train_test(ds)
    rows = sequence_rows(ds, ds.train)
    x, y = dataset_matrix(ds, rows), ds.y[rows]
    groups = train_groups(ds, grouped)
    if groups is not None:
        groups = ds.groups[rows]  # type: ignore[index]
    check_folds(y, ds.classes, folds, groups, "train")
    reset_gap = float(params.get("reset_gap", DEFAULT_RESET_GAP))
    with joblib_progress(folds, "folds", disable=not progress):
        scores = cross_validate(
            model_pipeline(kind, params, class_names=ds.classes, dropout=with_fill(dropout, ds)),
            x,
            y,
            groups=groups,
            cv=splitter(folds, seed, grouped),
            scoring=make_scorer(reset_gap),
            n_jobs=None,
            error_score="raise",
        )
    per_fold = [
        {"fold": i + 1}
        | {k: float(scores[f"test_{k}"][i]) for k in SCORE_KEYS}
        | {"loss": float(-scores["test_loss"][i]), "fit_seconds": float(scores["fit_time"][i])}
        for i in range(folds)
    ]
    summary = {
        k: {
            "mean": float(np.nanmean([f[k] for f in per_fold])),
            "std": float(np.nanstd([f[k] for f in per_fold])),
        }
        for k in (*SCORE_KEYS, "fit_seconds")
    }
    return {
        "dataset": {"path": str(ds.path), "sha256": ds.sha256, "rows": len(y)},
        "folds": folds,
        "groups": "blocks" if grouped else None,
        "seed": seed,
        "kind": kind,
        "params": params,
        "dropout": None if dropout is None else dropout_summary(dropout),
        "per_fold": per_fold,
        "summary": summary,
    }


def format_cv(result: dict[str, Any]) -> str:
    lines = [f"{'fold':>4}{'accuracy':>10}{'macro-F1':>10}{'loss':>10}"]
    for f in result["per_fold"]:
        lines.append(
            f"{f['fold']:>4}{f['accuracy']:>10.4f}{f['macro_f1']:>10.4f}{f['loss']:>10.4f}"
        )
    s = result["summary"]
    lines.append(
        f"{result['folds']}-fold CV on {result['dataset']['rows']} train rows"
        f"{' (time blocks kept whole)' if result['groups'] else ''}: "
        f"accuracy {s['accuracy']['mean']:.4f} ± {s['accuracy']['std']:.4f}, "
        f"macro-F1 {s['macro_f1']['mean']:.4f} ± {s['macro_f1']['std']:.4f}"
    )
    if "decision_accuracy" in s:
        lines.append(
            f"at decision points ({s['decision_share']['mean']:.1%} of the scans): accuracy "
            f"{s['decision_accuracy']['mean']:.4f}, macro-F1 {s['decision_macro_f1']['mean']:.4f}; "
            f"within ±2 scans: accuracy {s['near_decision_accuracy']['mean']:.4f}, macro-F1 "
            f"{s['near_decision_macro_f1']['mean']:.4f}"
        )
        lines.append(
            f"persistence baseline (the previous scan's label): accuracy "
            f"{s['persistence_accuracy']['mean']:.4f}, macro-F1 "
            f"{s['persistence_macro_f1']['mean']:.4f}; within ±2 scans of a decision "
            f"{s['persistence_near_decision_accuracy']['mean']:.4f}; at decision points 0"
        )
    return "\n".join(lines)


__all__ = ["SCORING", "check_folds", "format_cv", "run_cv", "splitter", "train_groups"]
