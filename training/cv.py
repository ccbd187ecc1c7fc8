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
from training.dataset import Dataset, require_train_test
from training.parallel import joblib_progress
from training.train import make_pipeline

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
) -> dict[str, Any]:
    """Cross-validate on the train split (the test split stays unseen); per fold and mean ± std."""
    require_train_test(ds)
    x, y = ds.x[ds.train], ds.y[ds.train]
    groups = train_groups(ds, grouped)
    check_folds(y, ds.classes, folds, groups, "train")
    with joblib_progress(folds, "folds", disable=not progress):
        scores = cross_validate(
            make_pipeline(**params),
            x,
            y,
            groups=groups,
            cv=splitter(folds, seed, grouped),
            scoring=SCORING,
            n_jobs=None,
            error_score="raise",
        )
    per_fold = [
        {
            "fold": i + 1,
            "accuracy": float(scores["test_accuracy"][i]),
            "macro_f1": float(scores["test_macro_f1"][i]),
            "loss": float(-scores["test_loss"][i]),
            "fit_seconds": float(scores["fit_time"][i]),
        }
        for i in range(folds)
    ]
    summary = {
        k: {
            "mean": float(np.mean([f[k] for f in per_fold])),
            "std": float(np.std([f[k] for f in per_fold])),
        }
        for k in ("accuracy", "macro_f1", "loss")
    }
    return {
        "dataset": {"path": str(ds.path), "sha256": ds.sha256, "rows": len(y)},
        "folds": folds,
        "groups": "blocks" if grouped else None,
        "seed": seed,
        "params": params,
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
    return "\n".join(lines)


__all__ = ["SCORING", "check_folds", "format_cv", "run_cv", "splitter", "train_groups"]
