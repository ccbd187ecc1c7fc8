"""Classification metrics as JSON-ready dicts, and the majority-class baseline to compare with."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from sklearn.metrics import (
    accuracy_score,
    confusion_matrix,
    f1_score,
    log_loss,
    precision_recall_fscore_support,
)


def classification_metrics(
    y_true: npt.NDArray[np.int64],
    y_pred: npt.NDArray[np.int64],
    classes: list[str],
    proba: npt.NDArray[np.floating] | None = None,
) -> dict[str, Any]:
    """Accuracy, macro-F1, per-class precision/recall/F1/support, the confusion matrix and loss.

    Labels are indices into ``classes``; confusion rows are true classes, columns predicted.
    """
    labels = np.arange(len(classes))
    precision, recall, f1, support = precision_recall_fscore_support(
        y_true, y_pred, labels=labels, zero_division=0
    )
    out: dict[str, Any] = {
        "n": len(y_true),
        "accuracy": float(accuracy_score(y_true, y_pred)),
        "macro_f1": float(
            f1_score(y_true, y_pred, labels=labels, average="macro", zero_division=0)
        ),
        "per_class": {
            c: {
                "precision": float(precision[i]),
                "recall": float(recall[i]),
                "f1": float(f1[i]),
                "support": int(support[i]),
            }
            for i, c in enumerate(classes)
        },
        "confusion": confusion_matrix(y_true, y_pred, labels=labels).tolist(),
    }
    if proba is not None:
        out["loss"] = float(log_loss(y_true, proba, labels=labels))
    return out


def majority_baseline(
    y_train: npt.NDArray[np.int64], y_test: npt.NDArray[np.int64], classes: list[str]
) -> dict[str, Any]:
    """Always predicting the most frequent training class: the score a model must beat."""
    majority = int(np.bincount(y_train, minlength=len(classes)).argmax())
    pred = np.full_like(y_test, majority)
    labels = np.arange(len(classes))
    return {
        "class": classes[majority],
        "accuracy": float(accuracy_score(y_test, pred)),
        "macro_f1": float(f1_score(y_test, pred, labels=labels, average="macro", zero_division=0)),
    }


__all__ = ["classification_metrics", "majority_baseline"]
