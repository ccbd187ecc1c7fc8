"""aisra.rls: RLS with forgetting against the direct weighted solve, reservoirpy's RLS, the
forgetting memory and the drift cap."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aisra.rls import RLS, weighted_solution


def data(n: int, inputs: int = 8, outputs: int = 3, seed: int = 0) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    Z = np.hstack([rng.standard_normal((n, inputs - 1)), np.ones((n, 1))])
    true = rng.standard_normal((inputs, outputs))
    codes = (Z @ true).argmax(axis=1)
    D = np.eye(outputs)[codes]  # classes as one-hot targets
    w0 = rng.standard_normal((inputs, outputs)) * 0.3
    return w0, Z, D


@pytest.mark.parametrize("lam", [1.0, 0.999, 0.99, 0.95])
@pytest.mark.parametrize("alpha", [1e-3, 1.0, 10.0])
def test_rls_is_the_exponentially_weighted_least_squares_solution(lam: float, alpha: float) -> None:
    w0, Z, D = data(120)
    rls = RLS(w0, forgetting=lam, alpha=alpha)
    for n, (z, d) in enumerate(zip(Z, D, strict=True), start=1):
        assert rls.update(z, d).accepted
        if n in (1, 5, 40, 120):
            direct = weighted_solution(w0, Z[:n], D[:n], lam, alpha)
            np.testing.assert_allclose(rls.W, direct, rtol=1e-7, atol=1e-8)
    assert rls.updates == 120 and rls.refused == 0


def test_rls_matches_reservoirpy() -> None:
    rpy = pytest.importorskip("reservoirpy.nodes")
    w0, Z, D = data(200, seed=3)
    for lam in (1.0, 0.99):
        ours = RLS(w0, forgetting=lam, alpha=1e-2)
        # Our bias is the constant-1 feature, so reservoirpy learns no separate bias.
        theirs = rpy.RLS(alpha=1e-2, forgetting=lam, Wout=w0.copy(), fit_bias=False)
        theirs.initialize(Z[:1], D[:1])
        for z, d in zip(Z, D, strict=True):
            ours.update(z, d)
            theirs.partial_fit(z[None, :], d[None, :])
        np.testing.assert_allclose(ours.W, theirs.Wout, rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose(ours.P, theirs.P, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("lam", [0.99, 0.98, 0.95])
def test_forgetting_memory_is_about_one_over_one_minus_lambda(lam: float) -> None:
    """Learn class 0 for a feature pattern, then switch the target to class 1: the readout's
    answer follows within about 1/(1 − λ) samples; with λ = 1 it takes about as long as the first
    target was held."""
    rng = np.random.default_rng(1)
    inputs = 6
    base = np.r_[rng.standard_normal(inputs - 1), 1.0]
    memory = 1.0 / (1.0 - lam)
    held = int(4 * memory)

    def switch_after(forgetting: float) -> int:
        rls = RLS(np.zeros((inputs, 2)), forgetting=forgetting, alpha=1.0)
        for _ in range(held):
            rls.update(
                base + 0.05 * rng.standard_normal(inputs) * np.r_[np.ones(inputs - 1), 0],
                [1.0, 0.0],
            )
        for k in range(1, 10 * held):
            rls.update(base, [0.0, 1.0])
            y = base @ rls.W
            if y[1] > y[0]:
                return k
        return 10 * held

    k = switch_after(lam)
    # Exponential weights: the new target wins when λ^k ≈ 1/2 of the old mass, k ≈ ln2/(1−λ).
    assert 0.3 * memory <= k <= 1.5 * memory, (k, memory)
    assert switch_after(1.0) >= 0.8 * held > 2 * k


def test_drift_cap_refuses_and_reports() -> None:
    w0, Z, D = data(200, seed=5)
    rls = RLS(w0, forgetting=1.0, alpha=1e-3, max_drift=0.5)
    results = [rls.update(z, 5 * (1 - d)) for z, d in zip(Z, D, strict=True)]  # fight W0
    refused = [r for r in results if not r.accepted]
    assert refused and rls.refused == len(refused)
    assert all(r.drift > 0.5 for r in refused)
    assert rls.drift <= 0.5 + 1e-12
    assert rls.updates + rls.refused == 200
    # A refused update changes nothing.
    w, p = rls.W.copy(), rls.P.copy()
    r = rls.update(Z[0], 1e6 * np.ones(3))
    assert not r.accepted and np.array_equal(rls.W, w) and np.array_equal(rls.P, p)
    rls.revert()
    assert np.array_equal(rls.W, w0) and rls.drift == 0.0


def test_non_finite_samples_and_bad_settings_are_refused() -> None:
    rls = RLS(np.zeros((3, 2)))
    assert not rls.update([np.nan, 1, 1], [1, 0]).accepted
    assert rls.refused == 1 and not rls.W.any()
    for bad in ({"forgetting": 0.0}, {"forgetting": 1.1}, {"alpha": 0.0}, {"max_drift": 0.0}):
        with pytest.raises(ValueError):
            RLS(np.zeros((3, 2)), **bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        rls.update([1, 2], [1, 0])
    assert math.isinf(RLS(np.zeros((2, 2))).max_drift)
