"""aisra.rls, the parts the adaptation safeguards use: priming with samples the readout already
fits (rehearsal), replayed samples (never capped, counted apart) and snapshot/restore (undo)."""

from __future__ import annotations

import numpy as np
import pytest

from aisra.rls import RLS, weighted_solution


def data(n: int, inputs: int = 6, outputs: int = 3, seed: int = 0) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    Z = np.hstack([rng.standard_normal((n, inputs - 1)), np.ones((n, 1))])
    w0 = rng.standard_normal((inputs, outputs))
    D = np.eye(outputs)[rng.integers(0, outputs, n)] * 4.0
    return w0, Z, D


def test_prime_is_updating_with_the_readouts_own_outputs() -> None:
    w0, Z, _ = data(40)
    primed = RLS(w0, alpha=2.0)
    primed.prime(Z)
    stepped = RLS(w0, alpha=2.0)
    for z in Z:
        assert stepped.update(z, z @ w0, replay=True).accepted
    np.testing.assert_array_equal(primed.W, w0)  # a fitted sample moves nothing
    np.testing.assert_allclose(stepped.W, w0, atol=1e-12)
    np.testing.assert_allclose(primed.P, stepped.P, atol=1e-10)
    assert primed.updates == primed.replayed == 0 and stepped.replayed == 40


def test_a_primed_readout_is_the_least_squares_with_the_primed_rows_in_it() -> None:
    """Corrections after priming reach the direct solve over [rehearsal rows (own outputs);
    corrections]: the rehearsal rows weigh against the corrections."""
    w0, Z, D = data(60, seed=3)
    R = Z[:40]
    rls = RLS(w0, alpha=1.0)
    rls.prime(R)
    for z, d in zip(Z[40:], D[40:], strict=True):
        rls.update(z, d)
    direct = weighted_solution(w0, np.vstack([R, Z[40:]]), np.vstack([R @ w0, D[40:]]))
    np.testing.assert_allclose(rls.W, direct, atol=1e-8)
    plain = RLS(w0, alpha=1.0)
    for z, d in zip(Z[40:], D[40:], strict=True):
        plain.update(z, d)
    # The primed readout keeps the rehearsal rows' outputs nearer the exported ones.
    assert np.linalg.norm(R @ (rls.W - w0)) < np.linalg.norm(R @ (plain.W - w0))


def test_replay_is_not_capped_and_not_counted_as_an_update() -> None:
    w0, Z, D = data(10, seed=1)
    rls = RLS(w0, max_drift=1e-9)
    assert not rls.update(Z[0], D[0]).accepted and rls.refused == 1
    r = rls.update(Z[0], D[0], replay=True)
    assert r.accepted and r.drift > 1e-9
    assert rls.updates == 0 and rls.replayed == 1 and rls.refused == 1


def test_restore_brings_back_the_snapshot_exactly() -> None:
    w0, Z, D = data(30, seed=2)
    rls = RLS(w0)
    for z, d in zip(Z[:10], D[:10], strict=True):
        rls.update(z, d)
    snap = rls.snapshot()
    w, p = rls.W.copy(), rls.P.copy()
    for z, d in zip(Z[10:], D[10:], strict=True):
        rls.update(z, d)
    assert not np.array_equal(rls.W, w)
    rls.restore(snap)
    assert np.array_equal(rls.W, w) and np.array_equal(rls.P, p)
    rls.update(Z[20], D[20])  # the snapshot is not aliased by later updates
    assert np.array_equal(snap[0], w) and np.array_equal(snap[1], p)
    assert rls.updates == 31  # the counters stay (undone updates were made)


def test_drift_measured_on_rows_is_in_the_outputs_whatever_the_scale() -> None:
    """The same readout written with features c times larger and weights c times smaller (an
    ESN's and an MLP's differ so) has the same outputs: the drift on rows is the same, the
    drift in the weights is not."""
    w0, Z, D = data(50, seed=4)
    drifts = {}
    for c in (1.0, 10.0):
        scale = np.ones(Z.shape[1])
        scale[:-1] = c  # the bias column stays 1
        rls = RLS(w0 / scale[:, None], alpha=1.0)
        rls.measure_on(Z[:30] * scale)
        assert rls.drift == 0.0
        w = rls.W0.copy()
        w[:-1] += 0.1 / c  # the same change of the outputs at both scales
        drifts[c] = (rls.drift_of(w), float(np.linalg.norm(w - rls.W0)))
        expected = np.linalg.norm(Z[:30] @ (w * scale[:, None] - w0)) / np.linalg.norm(Z[:30] @ w0)
        assert drifts[c][0] == pytest.approx(expected)
    assert drifts[1.0][0] == pytest.approx(drifts[10.0][0])
    assert drifts[1.0][1] == pytest.approx(10 * drifts[10.0][1])
    capped = RLS(w0, max_drift=0.05)
    capped.measure_on(Z[:30])
    results = [capped.update(z, 5 * d) for z, d in zip(Z[30:], D[30:], strict=True)]
    assert any(not r.accepted for r in results) and capped.drift <= 0.05
