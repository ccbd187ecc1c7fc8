"""The echo state network: its equations against reservoirpy, the echo state property, the ridge
readout against a direct solve, resets and washout, and what it learns that a memoryless MLP
cannot."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.model_selection import GridSearchCV, GroupKFold

from harness.memory_model import memory_rows
from training.esn import (
    ESNClassifier,
    fit_temperature,
    make_reservoir,
    pool_index,
    pool_min,
    ridge_readout,
    run_reservoir,
    softmax,
)
from training.models import model_pipeline
from training.temporal import with_meta

SMALL = {"units": 60, "leak": 0.3, "washout": 0, "pool": 12, "ridge": 1e-2, "seed": 1}


def test_states_match_reservoirpy_on_the_same_weights() -> None:
    """The fitted ESN's own W, W_in and b, run by reservoirpy's Reservoir, give its states."""
    rpy = pytest.importorskip("reservoirpy.nodes")
    X, y, _ = memory_rows(8, seed=3)
    esn = ESNClassifier(**SMALL).fit(X, y)
    mine = esn.states(X)  # one recording without gaps: one segment from x = 0
    u = pool_min(X[:, :-2], esn.pool_index_)
    res = rpy.Reservoir(units=60, lr=0.3, W=esn.W_, Win=esn.W_in_, bias=esn.b_)
    theirs = res.run(u)
    assert theirs.shape == mine.shape == (len(X), 60)
    np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-12)


def test_hand_computed_two_unit_case() -> None:
    W = np.array([[0.0, 0.5], [-0.5, 0.0]])
    W_in = np.array([[1.0], [2.0]])
    b = np.array([0.1, -0.1])
    u = np.array([[1.0], [0.0]])
    a = 0.5
    x1 = a * np.tanh(W_in[:, 0] * 1.0 + b)
    x2 = (1 - a) * x1 + a * np.tanh(W @ x1 + b)
    got = run_reservoir(u @ W_in.T + b, np.array([True, False]), W, a)
    np.testing.assert_allclose(got, [x1, x2], atol=1e-15)


def test_reservoir_has_the_asked_spectral_radius_and_density() -> None:
    W, W_in, b = make_reservoir(
        200, 5, spectral_radius=0.8, density=0.1, input_scaling=0.3, bias_scaling=0.2, seed=4
    )
    assert np.abs(np.linalg.eigvals(W)).max() == pytest.approx(0.8, rel=1e-9)
    assert 0.08 < (W != 0).mean() < 0.12
    assert np.abs(W_in).max() <= 0.3 and np.abs(b).max() <= 0.2


def test_echo_state_property_two_initial_states_converge() -> None:
    W, W_in, b = make_reservoir(
        100, 4, spectral_radius=0.9, density=0.1, input_scaling=0.5, bias_scaling=0.5, seed=0
    )
    u = np.random.default_rng(1).random((300, 4))
    drive = u @ W_in.T + b
    no_reset = np.zeros(300, dtype=bool)
    x_a = run_reservoir(drive, no_reset, W, 0.3, x0=np.full(100, 0.9))
    x_b = run_reservoir(drive, no_reset, W, 0.3, x0=-np.full(100, 0.9))
    gap = np.abs(x_a - x_b).max(axis=1)
    assert gap[0] > 0.5
    assert gap[-1] < 1e-6 * gap[0]
    assert (np.diff(gap[::25]) < 0).all()  # it shrinks along the way


def test_ridge_readout_equals_a_direct_least_squares_solve() -> None:
    rng = np.random.default_rng(2)
    states = rng.standard_normal((200, 30))
    targets = np.eye(3)[rng.integers(0, 3, 200)]
    beta = 0.7
    got = ridge_readout(states, targets, beta)
    # Augmented least squares: [Z; sqrt(β)·I'] w = [D; 0], the intercept unpenalised.
    Z = np.hstack([states, np.ones((200, 1))])
    P = np.sqrt(beta) * np.eye(31)[:30]
    direct = np.linalg.lstsq(np.vstack([Z, P]), np.vstack([targets, np.zeros((30, 3))]), None)[0]
    np.testing.assert_allclose(got, direct, atol=1e-10)
    assert got.dtype == np.float64


def test_temperature_keeps_the_argmax_and_lowers_the_loss() -> None:
    rng = np.random.default_rng(3)
    codes = rng.integers(0, 3, 300)
    logits = np.eye(3)[codes] * 0.3 + 0.1 * rng.standard_normal((300, 3))
    t = fit_temperature(logits, codes)

    def nll(p: np.ndarray) -> float:
        return float(-np.log(p[np.arange(300), codes]).mean())

    assert nll(softmax(t * logits)) < nll(softmax(logits))
    assert (softmax(t * logits).argmax(1) == logits.argmax(1)).all()


def test_state_resets_at_a_stamp_gap_and_washout_drops_states() -> None:
    X, y, _ = memory_rows(6, seed=0)
    esn = ESNClassifier(**SMALL).fit(X, y)
    n = len(X) // 2
    gapped = X.copy()
    gapped[n:, -1] += 5.0  # a 5 s gap: the second half is a new segment
    alone = esn.states(X[n:])  # the second half on its own, from x = 0
    np.testing.assert_allclose(esn.states(gapped)[n:], alone, atol=1e-12)
    assert not np.allclose(esn.states(X)[n:], alone)  # without the gap the state carries
    short_gap = X.copy()
    short_gap[n:, -1] += 0.3  # a dropped scan or two: the same segment
    assert not np.allclose(esn.states(short_gap)[n:], alone)
    other_bag = X.copy()
    other_bag[n:, -2] = 1.0
    np.testing.assert_allclose(esn.states(other_bag)[n:], alone, atol=1e-12)
    full = ESNClassifier(**(SMALL | {"washout": 5})).fit(gapped, y)
    assert full.n_states_fitted_ == len(X) - 2 * 5


def test_probabilities_and_sklearn_api() -> None:
    X, y, _ = memory_rows(10, seed=0)
    esn = ESNClassifier(**SMALL)
    copy = clone(esn)
    assert copy.get_params() == esn.get_params()
    copy.fit(X, y)
    p = copy.predict_proba(X)
    assert p.shape == (len(X), 3)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-12)
    assert (p >= 0).all()
    assert set(copy.predict(X)) <= set(y)
    with pytest.raises(ValueError, match="leak takes"):
        ESNClassifier(leak=0.0).fit(X, y)


def test_pool_takes_the_minimum_of_each_sector() -> None:
    idx = pool_index(12, 4)
    assert idx.shape == (4, 3)
    assert sorted(np.unique(idx)) == list(range(12))  # every beam in some sector
    r = np.arange(12, dtype=np.float64)[None, :] + 1.0
    r[0, 5] = 0.0
    pooled = pool_min(r, idx)
    sector_of_5 = int(np.flatnonzero((idx == 5).any(axis=1))[0])
    assert pooled[0, sector_of_5] == 0.0
    assert pool_index(12, None).shape == (12, 1)


def test_memory_solves_what_a_memoryless_model_cannot() -> None:
    """On the hold scans (identical whichever way the driver turns) the MLP guesses; the ESN
    remembers the cue."""
    X, y, _ = memory_rows(60, seed=0)
    Xt, yt, phase = memory_rows(30, seed=1)
    hold = phase == 1
    esn = model_pipeline("esn", SMALL | {"units": 100}).fit(X, y)
    mlp = model_pipeline("mlp", {"hidden": (16,), "epochs": 30, "seed": 0}).fit(X, y)
    esn_hold = (esn.predict(Xt)[hold] == yt[hold]).mean()
    mlp_hold = (mlp.predict(Xt)[hold] == yt[hold]).mean()
    assert esn_hold > 0.9
    assert mlp_hold < 0.75
    # The same scans in a shuffled order (no memory to use) bring the ESN down too.
    order = np.random.default_rng(0).permutation(len(Xt))
    shuffled = with_meta(Xt[order, :-2], np.zeros(len(Xt)), np.arange(len(Xt)) * 0.1)
    assert (esn.predict(shuffled)[hold[order]] == yt[order][hold[order]]).mean() < 0.75


def test_grid_search_over_esn_parameters_with_block_groups() -> None:
    X, y, _ = memory_rows(40, seed=0)
    groups = np.arange(len(X)) // 48
    search = GridSearchCV(
        model_pipeline("esn", SMALL),
        {"mlp__ridge": [1e-3, 1.0], "mlp__leak": [0.3, 1.0]},
        cv=GroupKFold(3),
        refit=False,
    ).fit(X, y, groups=groups)
    scores = dict(
        zip(
            map(str, search.cv_results_["params"]),
            search.cv_results_["mean_test_score"],
            strict=True,
        )
    )
    assert len(scores) == 4
    # No leak (a = 1) forgets the cue within a few steps; a leaky reservoir remembers it.
    best = search.cv_results_["params"][int(np.argmax(search.cv_results_["mean_test_score"]))]
    assert best["mlp__leak"] == 0.3
