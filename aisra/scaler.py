"""Min-max scaler parameters as JSON (scikit-learn's ``MinMaxScaler`` semantics, no pickle).

``X_scaled = X * scale + min``, where ``scale = (hi - lo) / (data_max - data_min)`` and
``min = lo - data_min * scale``; constant features get ``scale = (hi - lo)`` as in scikit-learn.
"""

from __future__ import annotations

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


def scaler_arrays(d: dict[str, Any]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``(scale, min)`` from a scaler dict, checked."""
    if not isinstance(d, dict) or d.get("kind") != KIND:
        raise AisraError(f"not a {KIND} scaler")
    scale = np.asarray(d["scale"], dtype=np.float64)
    offset = np.asarray(d["min"], dtype=np.float64)
    if scale.shape != offset.shape or scale.ndim != 1 or not np.isfinite(scale).all():
        raise AisraError("scaler's scale and min must be finite vectors of one length")
    return scale, offset


def transform(x: npt.ArrayLike, d: dict[str, Any]) -> npt.NDArray[np.float64]:
    scale, offset = scaler_arrays(d)
    return np.asarray(x, dtype=np.float64) * scale + offset


def scaler_from_dict(d: dict[str, Any]) -> MinMaxScaler:
    """A fitted scikit-learn ``MinMaxScaler`` rebuilt from its dict."""
    from sklearn.preprocessing import MinMaxScaler

    scale, offset = scaler_arrays(d)
    s = MinMaxScaler(feature_range=tuple(d["feature_range"]))
    s.scale_ = scale
    s.min_ = offset
    s.data_min_ = np.asarray(d["data_min"], dtype=np.float64)
    s.data_max_ = np.asarray(d["data_max"], dtype=np.float64)
    s.data_range_ = s.data_max_ - s.data_min_
    s.n_samples_seen_ = int(d["n_samples_seen"])
    s.n_features_in_ = int(scale.shape[0])
    return s
