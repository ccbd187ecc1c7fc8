"""Recursive least squares with a forgetting factor for a linear readout (numpy only).

The readout maps features ``z`` (``(inputs,)``, a constant 1 included by the caller when it wants
a bias) to outputs ``y = zᵀ W`` (``W`` ``(inputs, outputs)``; a classifier's targets are one-hot
rows). One update with the sample ``(z, d)`` (``../shared/docs/reservoirs.md`` §3)::

    k = P z / (λ + zᵀ P z)
    W ← W + k (d − zᵀ W)
    P ← (P − k zᵀ P) / λ

with ``P(0) = I / α``. After ``n`` samples ``W`` is exactly the minimiser of the exponentially
weighted, prior-anchored least squares

    Σᵢ λⁿ⁻ⁱ ‖dᵢ − Wᵀ zᵢ‖² + λⁿ α ‖W − W₀‖²_F

(:func:`weighted_solution` computes it directly), so the exported weights ``W₀`` are the prior:
a small α lets the first corrections move the readout a lot, a large one keeps it near ``W₀``;
λ = 1 never forgets, λ < 1 remembers about ``1 / (1 − λ)`` samples.

The drift cap: ``drift = ‖W − W₀‖_F / ‖W₀‖_F`` (absolute when ``W₀`` is zero), or, given
sample rows ``R`` (:meth:`RLS.measure_on`), in the outputs: ``‖R (W − W₀)‖_F / ‖R W₀‖_F``, how
far the readout's outputs on those rows moved, relative to their size, whatever the scale of
the features and weights. An update that would take the drift beyond ``max_drift`` is refused
whole (``W`` and ``P`` stay) and reported.
A *replayed* sample (``update(..., replay=True)``: a rehearsal scan whose target is the exported
readout's own output) is never capped and is counted in ``replayed``, not ``updates``.
:meth:`RLS.snapshot` and :meth:`RLS.restore` keep and bring back ``(W, P)`` (an update undone).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
SYMMETRISE_EVERY = 64


@dataclass(frozen=True)
class Update:
    """What one :meth:`RLS.update` did: ``accepted`` (False: refused by the drift cap), the
    a-priori error norm ``‖d − zᵀW‖`` and the drift after it (the drift it would have had, when
    refused)."""

    accepted: bool
    error: float
    drift: float


class RLS:
    """RLS with forgetting ``forgetting`` (λ in (0, 1]) and ``P0 = I / alpha`` from ``weights``."""

    def __init__(
        self,
        weights: npt.ArrayLike,
        forgetting: float = 1.0,
        alpha: float = 1.0,
        max_drift: float = math.inf,
    ) -> None:
        w0 = np.array(weights, dtype=np.float64)
        if w0.ndim != 2:
            raise ValueError(f"weights must be (inputs, outputs), got shape {w0.shape}")
        check_rls(forgetting, alpha, max_drift)
        self.W0 = w0
        self.W = w0.copy()
        self.forgetting = float(forgetting)
        self.alpha = float(alpha)
        self.max_drift = float(max_drift)
        self.P = np.eye(w0.shape[0]) / self.alpha
        self._norm0 = float(np.linalg.norm(w0))
        self._rows: F64 | None = None
        self.updates = 0
        self.refused = 0
        self.replayed = 0

    @property
    def inputs(self) -> int:
        return int(self.W.shape[0])

    def measure_on(self, rows: npt.ArrayLike) -> None:
        """Measure the drift in the outputs on ``rows`` ``(n, inputs)`` from now on."""
        r = np.asarray(rows, dtype=np.float64).reshape(-1, self.inputs)
        self._rows = r
        self._norm0 = float(np.linalg.norm(r @ self.W0))

    def drift_of(self, w: F64) -> float:
        dw = w - self.W0
        d = float(np.linalg.norm(dw if self._rows is None else self._rows @ dw))
        return d / self._norm0 if self._norm0 > 0 else d

    @property
    def drift(self) -> float:
        return self.drift_of(self.W)

    def update(self, z: npt.ArrayLike, target: npt.ArrayLike, *, replay: bool = False) -> Update:
        """One sample; O(inputs²). Non-finite features or targets are refused; ``replay``: not
        capped, counted in :attr:`replayed`."""
        zv = np.asarray(z, dtype=np.float64).reshape(-1)
        d = np.asarray(target, dtype=np.float64).reshape(-1)
        if zv.shape[0] != self.inputs or d.shape[0] != self.W.shape[1]:
            raise ValueError(
                f"a sample needs {self.inputs} features and {self.W.shape[1]} targets, "
                f"got {zv.shape[0]} and {d.shape[0]}"
            )
        err = d - zv @ self.W
        if not (np.isfinite(zv).all() and np.isfinite(err).all()):
            self.refused += 1
            return Update(False, math.inf, self.drift)
        lam = self.forgetting
        Pz = self.P @ zv
        k = Pz / (lam + zv @ Pz)
        w_new = self.W + np.outer(k, err)
        drift = self.drift_of(w_new)
        if drift > self.max_drift and not replay:
            self.refused += 1
            return Update(False, float(np.linalg.norm(err)), drift)
        # P ← (P − k (Pz)ᵀ) / λ  (P symmetric, so zᵀP = (Pz)ᵀ), in place; re-symmetrised every
        # SYMMETRISE_EVERY updates against rounding.
        P = self.P
        P -= np.outer(k, Pz)
        if lam != 1.0:
            P *= 1.0 / lam
        self.W = w_new
        if replay:
            self.replayed += 1
        else:
            self.updates += 1
        if (self.updates + self.replayed) % SYMMETRISE_EVERY == 0:
            self.P = 0.5 * (P + P.T)
        return Update(True, float(np.linalg.norm(err)), drift)

    def prime(self, rows: npt.ArrayLike) -> None:
        """Samples the readout fits as it is (their targets its own outputs ``rows · W``): ``W``
        stays, ``P ← (P⁻¹ + ZᵀZ)⁻¹``, the same as updating with each at λ = 1 (uncounted)."""
        z = np.asarray(rows, dtype=np.float64).reshape(-1, self.inputs)
        info = np.linalg.inv(self.P) + z.T @ z
        p = np.linalg.inv(info)
        self.P = 0.5 * (p + p.T)

    def snapshot(self) -> tuple[F64, F64]:
        """Copies of ``(W, P)``, for :meth:`restore`."""
        return self.W.copy(), self.P.copy()

    def restore(self, snap: tuple[F64, F64]) -> None:
        """``(W, P)`` as :meth:`snapshot` kept them (the counters stay)."""
        self.W, self.P = snap[0].copy(), snap[1].copy()

    def revert(self) -> None:
        """Back to the exported weights and ``P0`` (the counters stay)."""
        self.W = self.W0.copy()
        self.P = np.eye(self.inputs) / self.alpha


def check_rls(forgetting: float, alpha: float, max_drift: float) -> None:
    if not (0.0 < forgetting <= 1.0):
        raise ValueError(f"forgetting must be in (0, 1], got {forgetting}")
    if not (math.isfinite(alpha) and alpha > 0.0):
        raise ValueError(f"alpha must be a positive number, got {alpha}")
    if not (max_drift > 0.0) or math.isnan(max_drift):
        raise ValueError(f"max_drift must be positive (inf: no cap), got {max_drift}")


def weighted_solution(
    w0: npt.ArrayLike,
    Z: npt.ArrayLike,
    D: npt.ArrayLike,
    forgetting: float = 1.0,
    alpha: float = 1.0,
) -> F64:
    """The direct solve of the weighted least squares that :class:`RLS` reaches after ``Z``, ``D``
    (rows in order, the newest last)."""
    w = np.asarray(w0, dtype=np.float64)
    Zm = np.asarray(Z, dtype=np.float64)
    Dm = np.asarray(D, dtype=np.float64)
    n = len(Zm)
    lam = float(forgetting)
    weights = lam ** (n - 1 - np.arange(n))
    prior = lam**n * alpha
    A = prior * np.eye(w.shape[0]) + (Zm * weights[:, None]).T @ Zm
    B = prior * w + (Zm * weights[:, None]).T @ Dm
    result: F64 = np.asarray(np.linalg.solve(A, B), dtype=np.float64)
    return result


__all__ = ["RLS", "Update", "check_rls", "weighted_solution"]
