"""An echo state network classifier: a fixed leaky-integrator reservoir and a ridge readout.

The equations (``../shared/docs/reservoirs.md`` §1, without output feedback)::

    u(n)   = min over each of `pool` sectors of the (scaled) scan n
    x(n)   = (1 − a) · x(n−1) + a · tanh(W_in · u(n) + W · x(n−1) + b)   (+ σ ξ while fitting)
    y(n)   = W_out · [x(n); 1]
    p(n)   = softmax(T · y(n))

``W`` is sparse random (``density`` of its entries non-zero, normal values) rescaled to spectral
radius ``spectral_radius``; ``W_in`` is uniform in ``±input_scaling``, ``b`` uniform in
``±bias_scaling``; ``a`` is ``leak``; σ is ``noise`` (added to the state while the training states
are collected, never at prediction). ``x`` is zero at the start of each segment (a recording's
start, or a gap longer than ``reset_gap`` seconds: :mod:`training.temporal`), and the first
``washout`` states of every segment are left out of the fit.

The readout is the ridge solution ``W_out = (ZᵀZ + βI)⁻¹ ZᵀD`` in float64 (``Z`` the collected
states with a constant 1 column that is not penalised, ``D`` the one-hot classes, β ``ridge``),
then one temperature ``T`` fitted on the training states by minimising the log-loss, so that the
outputs are class probabilities (the controller's confidence floor and its vote read them). ``T``
does not change the argmax. No backpropagation anywhere.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.class_weight import compute_class_weight
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted

from training.temporal import (
    DEFAULT_RESET_GAP,
    augment_rows,
    segment_starts,
    split_meta,
    steps_since_start,
)
from training.temporal_params import check_temporal


def pool_index(beams: int, pool: int | None) -> npt.NDArray[np.intp]:
    """``(sectors, width)`` beam indices: sector ``p`` centred on beam ``p·beams/pool``.

    ``pool`` ``None``, 0 or ≥ ``beams``: every beam its own sector. A short sector repeats its
    last beam (a repeat does not change a minimum).
    """
    if not pool or pool >= beams:
        return np.arange(beams, dtype=np.intp)[:, None]
    edges = np.round(np.linspace(0, beams, pool + 1)).astype(int)
    sizes = np.diff(edges)
    width = int(sizes.max())
    idx = np.empty((pool, width), dtype=np.intp)
    for p in range(pool):
        j = np.minimum(np.arange(width), sizes[p] - 1)
        idx[p] = (edges[p] + j - sizes[p] // 2) % beams
    return idx


def pool_min(ranges: npt.NDArray[np.float64], index: npt.NDArray[np.intp]) -> npt.NDArray[Any]:
    """The minimum within each sector (the conservative choice: the nearest return counts)."""
    result: npt.NDArray[Any] = ranges[:, index].min(axis=2)
    return result


def make_reservoir(
    units: int,
    n_inputs: int,
    *,
    spectral_radius: float,
    density: float,
    input_scaling: float,
    bias_scaling: float,
    seed: int,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``(W, W_in, b)``: sparse ``W`` at the given spectral radius, dense ``W_in`` and ``b``."""
    rng = np.random.default_rng(seed)
    mask = rng.random((units, units)) < density
    W = np.where(mask, rng.standard_normal((units, units)), 0.0)
    radius = float(np.abs(np.linalg.eigvals(W)).max()) if W.any() else 0.0
    if radius > 0:
        W *= spectral_radius / radius
    W_in = rng.uniform(-1.0, 1.0, (units, n_inputs)) * input_scaling
    b = rng.uniform(-1.0, 1.0, units) * bias_scaling
    return W, W_in, b


def run_reservoir(
    drive: npt.NDArray[np.float64],
    starts: npt.NDArray[np.bool_],
    W: npt.NDArray[np.float64],
    leak: float,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
    x0: npt.NDArray[np.float64] | None = None,
) -> npt.NDArray[np.float64]:
    """The states after each row: ``drive`` is ``W_in·u + b`` per row; reset to 0 at ``starts``
    (``x0`` is the state before the first row when it does not start a segment)."""
    n, units = drive.shape
    states = np.empty((n, units), dtype=np.float64)
    x = np.zeros(units) if x0 is None else np.array(x0, dtype=np.float64)
    WT = np.ascontiguousarray(W.T)
    keep = 1.0 - leak
    for i in range(n):
        if starts[i]:
            x = np.zeros(units)
        x = keep * x + leak * np.tanh(drive[i] + x @ WT)
        if noise and rng is not None:
            x = x + noise * rng.standard_normal(units)
        states[i] = x
    return states


def ridge_readout(
    states: npt.NDArray[np.float64],
    targets: npt.NDArray[np.float64],
    ridge: float,
    weights: npt.NDArray[np.float64] | None = None,
) -> npt.NDArray[np.float64]:
    """``W_out`` (``(units + 1, outputs)``, last row the intercept) by the normal equations
    in float64: ``(ZᵀZ + βI′)⁻¹ ZᵀD`` with ``Z = [states, 1]``, ``I′`` leaving the intercept
    unpenalised."""
    Z = np.hstack([states.astype(np.float64), np.ones((len(states), 1))])
    Zw = Z if weights is None else Z * weights[:, None]
    A = Zw.T @ Z
    penalty = np.full(Z.shape[1], float(ridge))
    penalty[-1] = 0.0
    A[np.diag_indices_from(A)] += penalty
    result: npt.NDArray[np.float64] = np.linalg.solve(A, Zw.T @ targets.astype(np.float64))
    return result


def softmax(z: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    result: npt.NDArray[np.float64] = e / e.sum(axis=1, keepdims=True)
    return result


def fit_temperature(logits: npt.NDArray[np.float64], codes: npt.NDArray[np.int64]) -> float:
    """The ``T`` minimising the mean log-loss of ``softmax(T·logits)`` (golden-section on log T)."""

    def nll(log_t: float) -> float:
        p = softmax(math.exp(log_t) * logits)
        return float(-np.log(np.maximum(p[np.arange(len(codes)), codes], 1e-300)).mean())

    lo, hi = math.log(1e-2), math.log(1e4)
    g = (math.sqrt(5) - 1) / 2
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    fc, fd = nll(c), nll(d)
    for _ in range(60):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = nll(c)
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = nll(d)
    return math.exp((lo + hi) / 2)


class ESNClassifier(ClassifierMixin, BaseEstimator):
    """A leaky-integrator echo state network with a ridge readout (see the module docstring).

    Takes ``[ranges…, recording, t]`` rows (:mod:`training.temporal`), ranges already scaled.
    ``augment="mirror"`` adds each training recording mirrored (``class_names`` names the label
    codes). Fitted: ``classes_``, ``W_``, ``W_in_``, ``b_``, ``W_out_``, ``temperature_``,
    ``pool_index_``, ``n_features_in_`` (the beams), ``n_states_fitted_``.
    """

    def __init__(
        self,
        units: int = 400,
        leak: float = 0.3,
        spectral_radius: float = 0.9,
        input_scaling: float = 0.5,
        bias_scaling: float = 0.5,
        density: float = 0.1,
        ridge: float = 1.0,
        washout: int = 10,
        pool: int | None = 36,
        noise: float = 0.0,
        reset_gap: float = DEFAULT_RESET_GAP,
        class_weight: str | None = None,
        augment: str | None = None,
        class_names: Sequence[str] | None = None,
        seed: int = 0,
    ) -> None:
        self.units = units
        self.leak = leak
        self.spectral_radius = spectral_radius
        self.input_scaling = input_scaling
        self.bias_scaling = bias_scaling
        self.density = density
        self.ridge = ridge
        self.washout = washout
        self.pool = pool
        self.noise = noise
        self.reset_gap = reset_gap
        self.class_weight = class_weight
        self.augment = augment
        self.class_names = class_names
        self.seed = seed

    def _inputs(self, ranges: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return pool_min(ranges, self.pool_index_)

    def drive(self, ranges: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """``W_in · u + b`` for each row of scaled ranges."""
        result: npt.NDArray[np.float64] = self._inputs(ranges) @ self.W_in_.T + self.b_
        return result

    def fit(self, X: Any, y: Any) -> ESNClassifier:
        for key in ("units", "leak", "spectral_radius", "input_scaling", "bias_scaling",
                    "density", "ridge", "washout", "pool", "noise", "reset_gap"):  # fmt: skip
            check_temporal(key, getattr(self, key))
        X, y = augment_rows(np.asarray(X, dtype=np.float64), np.asarray(y), self.augment,
                            self.class_names)  # fmt: skip
        check_classification_targets(y)
        ranges, rec, t = split_meta(X)
        self.classes_, codes = np.unique(y, return_inverse=True)
        if len(self.classes_) < 2:
            raise ValueError("the training labels hold one class only; a classifier needs two")
        self.n_features_in_ = ranges.shape[1]
        self.pool_index_ = pool_index(ranges.shape[1], self.pool)
        self.W_, self.W_in_, self.b_ = make_reservoir(
            int(self.units),
            len(self.pool_index_),
            spectral_radius=float(self.spectral_radius),
            density=float(self.density),
            input_scaling=float(self.input_scaling),
            bias_scaling=float(self.bias_scaling),
            seed=int(self.seed),
        )
        starts = segment_starts(rec, t, float(self.reset_gap))
        rng = np.random.default_rng(int(self.seed) + 1)
        states = run_reservoir(self.drive(ranges), starts, self.W_, float(self.leak),
                               float(self.noise), rng)  # fmt: skip
        keep = steps_since_start(starts) >= int(self.washout)
        if keep.sum() < 2 * len(self.classes_):
            raise ValueError(
                f"washout {self.washout} leaves {int(keep.sum())} training states: the sequences "
                "are shorter than the washout (lower it, or raise reset_gap)"
            )
        targets = np.eye(len(self.classes_))[codes[keep]]
        weights = None
        if self.class_weight is not None:
            w = compute_class_weight(self.class_weight, classes=np.arange(len(self.classes_)),
                                     y=codes[keep])  # fmt: skip
            weights = w[codes[keep]]
        self.W_out_ = ridge_readout(states[keep], targets, float(self.ridge), weights)
        logits = self._logits(states[keep])
        self.temperature_ = fit_temperature(logits, codes[keep].astype(np.int64))
        self.n_states_fitted_ = int(keep.sum())
        return self

    def _logits(self, states: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        result: npt.NDArray[np.float64] = states @ self.W_out_[:-1] + self.W_out_[-1]
        return result

    def states(self, X: Any) -> npt.NDArray[np.float64]:
        """The reservoir states after each row (no noise), reset as in ``fit``."""
        check_is_fitted(self, "W_out_")
        ranges, rec, t = split_meta(X)
        if ranges.shape[1] != self.n_features_in_:
            raise ValueError(f"X has {ranges.shape[1]} ranges, the ESN {self.n_features_in_}")
        starts = segment_starts(rec, t, float(self.reset_gap))
        return run_reservoir(self.drive(ranges), starts, self.W_, float(self.leak))

    def predict_proba(self, X: Any) -> npt.NDArray[np.float64]:
        return softmax(self.temperature_ * self._logits(self.states(X)))

    def predict(self, X: Any) -> npt.NDArray[Any]:
        result: npt.NDArray[Any] = self.classes_[self.predict_proba(X).argmax(axis=1)]
        return result

    def step(
        self, scaled: npt.NDArray[np.float64], state: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """One step of the reference implementation: ``(probabilities, new state)``."""
        drive = self.drive(np.asarray(scaled, dtype=np.float64).reshape(1, -1))[0]
        x = (1.0 - self.leak) * state + self.leak * np.tanh(drive + self.W_ @ state)
        return softmax(self.temperature_ * self._logits(x[None, :]))[0], x


__all__ = [
    "ESNClassifier",
    "fit_temperature",
    "make_reservoir",
    "pool_index",
    "pool_min",
    "ridge_readout",
    "run_reservoir",
    "softmax",
]
