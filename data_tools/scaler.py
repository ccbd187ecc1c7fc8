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
