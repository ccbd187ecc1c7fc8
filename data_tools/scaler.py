"""Min-max scaler parameters as JSON (scikit-learn's ``MinMaxScaler`` semantics, no pickle).

``X_scaled = X * scale + min``, where ``scale = (hi - lo) / (data_max - data_min)`` and
``min = lo - data_min * scale``; constant features get ``scale = (hi - lo)`` as in scikit-learn.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from aisra.errors import AisraError

if TYPE_CHECKING:
    from sklearn.preprocessing import MinMaxScaler

KIND = "min_max"


def scaler_to_dict(scaler: MinMaxScaler) -> dict[str, Any]:
    """The fitted attributes of a scikit-learn ``MinMaxScaler`` as a JSON-ready dict."""
    lo, hi = scaler.feature_range
    return {
        "kind": KIND,
        "feature_range": [float(lo), float(hi)],
        "n_samples_seen": int(scaler.n_samples_seen_),
        "data_min": scaler.data_min_.astype(float).tolist(),
        "data_max": scaler.data_max_.astype(float).tolist(),
        "scale": scaler.scale_.astype(float).tolist(),
        "min": scaler.min_.astype(float).tolist(),
    }


def fit_scaler(parts: Sequence[npt.NDArray[np.float32]], chunk: int = 16384) -> dict[str, Any]:
    """scikit-learn's ``MinMaxScaler`` fitted chunk by chunk (bounded memory), as a dict."""
    from sklearn.preprocessing import MinMaxScaler

    scaler = MinMaxScaler()
    for x in parts:
        for start in range(0, len(x), chunk):
            scaler.partial_fit(x[start : start + chunk])
    return scaler_to_dict(scaler)


def scaler_from_dict(d: dict[str, Any], features: int, path: Path | str) -> MinMaxScaler:
    """A fitted scikit-learn ``MinMaxScaler`` with the parameters of ``d`` (no refit).

    ``features`` is the width of the rows it will scale; a scaler of another width, or one whose
    fields do not fit together, raises :class:`AisraError` naming ``path``.
    """
    from sklearn.preprocessing import MinMaxScaler

    try:
        scale, offset = scaler_arrays(d)
        lo, hi = (float(v) for v in d["feature_range"])
        data_min = np.asarray(d["data_min"], dtype=np.float64)
        data_max = np.asarray(d["data_max"], dtype=np.float64)
        seen = int(d["n_samples_seen"])
    except (AisraError, KeyError, TypeError, ValueError) as e:
        raise AisraError(f"not a usable scaler: {e}", path) from None
    if not data_min.shape == data_max.shape == scale.shape:
        raise AisraError("the scaler's data_min, data_max and scale differ in length", path)
    if scale.shape[0] != features:
        raise AisraError(
            f"the scaler has {scale.shape[0]} features but the training rows {features}", path
        )
    scaler = MinMaxScaler(feature_range=(lo, hi))
    scaler.scale_, scaler.min_ = scale, offset
    scaler.data_min_, scaler.data_max_ = data_min, data_max
    scaler.data_range_ = data_max - data_min
    scaler.n_samples_seen_ = seen
    scaler.n_features_in_ = features
    return scaler


def scaler_arrays(d: dict[str, Any]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``(scale, min)`` from a scaler dict, checked."""
    if not isinstance(d, dict) or d.get("kind") != KIND:
        raise AisraError(f"not a {KIND} scaler")
    scale = np.asarray(d["scale"], dtype=np.float64)
    offset = np.asarray(d["min"], dtype=np.float64)
    if scale.shape != offset.shape or scale.ndim != 1 or not np.isfinite(scale).all():
        raise AisraError("scaler's scale and min must be finite vectors of one length")
    return scale, offset
