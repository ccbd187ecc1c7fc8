"""The three model kinds of ``aisra-train --model``: one pipeline shape for all of them.

Every pipeline is ``[("scale", RangeScaler), ("mlp", estimator)]`` over ``[ranges…, recording,
t]`` rows (:mod:`training.temporal`): the scaler min-max scales the ranges (fitted on the rows
the pipeline is fitted on, or the dataset's train-split ``scaler.json`` in the final fit) and
passes the two time columns through; the estimator is

- ``mlp``: :class:`training.history.SequenceMLP` with ``window=0`` (the study's network, which
  ignores the time columns);
- ``history``: :class:`training.history.SequenceMLP` (default ``window`` 2);
- ``esn``: :class:`training.esn.ESNClassifier`.

The step is called ``mlp`` for all three so that grid keys read ``mlp__<param>`` everywhere.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.pipeline import Pipeline

from data_tools.scaler import scaler_arrays, scaler_to_dict
from training.augment_dropout import DropoutAugment, DropoutPipeline
from training.esn import ESNClassifier
from training.history import SequenceMLP
from training.temporal import DEFAULT_RESET_GAP, N_META, split_meta

MODEL_KINDS = ("mlp", "history", "esn")
MLP_KEYS = (
    "hidden",
    "init",
    "optimizer",
    "learning_rate",
    "batch_size",
    "epochs",
    "class_weight",
    "patience",
    "validation_fraction",
    "seed",
    "n_threads",
    "verbose",
)
KIND_KEYS: dict[str, tuple[str, ...]] = {
    "mlp": (*MLP_KEYS, "augment", "reset_gap"),
    "history": (*MLP_KEYS, "window", "features", "augment", "reset_gap"),
    "esn": (
        "units",
        "leak",
        "spectral_radius",
        "input_scaling",
        "bias_scaling",
        "density",
        "ridge",
        "washout",
        "pool",
        "noise",
        "reset_gap",
        "class_weight",
        "augment",
        "seed",
    ),
}


class RangeScaler(TransformerMixin, BaseEstimator):
    """Min-max scaling of the ranges; the time columns pass through unchanged.

    ``scaler`` (a :mod:`data_tools.scaler` dict) fixes the scaling (fitting learns nothing);
    ``None`` fits a min-max scaler on the rows given to ``fit``.
    """

    def __init__(self, scaler: dict[str, Any] | None = None) -> None:
        self.scaler = scaler

    def fit(self, X: Any, y: Any = None) -> RangeScaler:
        ranges, _, _ = split_meta(X)
        if self.scaler is not None:
            scale, _ = scaler_arrays(self.scaler)
            if len(scale) != ranges.shape[1]:
                raise ValueError(
                    f"the scaler has {len(scale)} features, the rows {ranges.shape[1]}"
                )
            self.scaler_ = dict(self.scaler)
        else:
            from sklearn.preprocessing import MinMaxScaler

            self.scaler_ = scaler_to_dict(MinMaxScaler().fit(ranges))
        self.scale_, self.offset_ = scaler_arrays(self.scaler_)
        self.n_features_in_ = ranges.shape[1] + N_META
        return self

    def transform(self, X: Any) -> npt.NDArray[np.float64]:
        a = np.array(X, dtype=np.float64)
        a[:, :-N_META] = a[:, :-N_META] * self.scale_ + self.offset_
        return a


def make_estimator(
    kind: str, params: dict[str, Any], class_names: Sequence[str] | None = None
) -> ESNClassifier | SequenceMLP:
    """The estimator of ``kind`` with the parameters of ``params`` that it takes."""
    if kind not in MODEL_KINDS:
        raise ValueError(f"unknown model kind {kind!r}; choose from {', '.join(MODEL_KINDS)}")
    mine = {k: v for k, v in params.items() if k in KIND_KEYS[kind]}
    names = list(class_names) if class_names is not None else None
    if kind == "esn":
        return ESNClassifier(**mine, class_names=names)
    if kind == "mlp":
        mine["window"] = 0
    return SequenceMLP(**mine, class_names=names)


def model_pipeline(
    kind: str,
    params: dict[str, Any],
    class_names: Sequence[str] | None = None,
    scaler: dict[str, Any] | None = None,
    dropout: DropoutAugment | None = None,
) -> Pipeline:
    """``RangeScaler`` then the estimator of ``kind`` (see the module docstring); with
    ``dropout`` (``--augment dropout``), a :class:`~training.augment_dropout.DropoutPipeline`
    that adds masked copies of the rows it is fitted on."""
    steps = [("scale", RangeScaler(scaler)), ("mlp", make_estimator(kind, params, class_names))]
    if dropout is None:
        return Pipeline(steps)
    gap = float(params.get("reset_gap", DEFAULT_RESET_GAP))
    return DropoutPipeline(steps, dropout=dropout, reset_gap=gap)


__all__ = ["KIND_KEYS", "MODEL_KINDS", "RangeScaler", "make_estimator", "model_pipeline"]
