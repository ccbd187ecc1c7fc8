"""The estimator: learns, repeats itself for a seed, and behaves as scikit-learn expects."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.experimental import enable_halving_search_cv  # noqa: F401
from sklearn.model_selection import (
    GridSearchCV,
    HalvingGridSearchCV,
    StratifiedKFold,
    cross_val_score,
    train_test_split,
)
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import MinMaxScaler

from training.estimator import MLPClassifier

CLASSES = ("forward", "left", "right")


Rows = Callable[..., tuple[np.ndarray, np.ndarray]]


@pytest.fixture
def data(synthetic: Rows) -> tuple[np.ndarray, np.ndarray]:
    return synthetic(300, 24, CLASSES, seed=1)


def tiny(**kw: object) -> MLPClassifier:
    return MLPClassifier(**({"hidden": (16,), "epochs": 20, "batch_size": 16} | kw))  # type: ignore[arg-type]


def pipeline(**kw: object) -> Pipeline:
    return Pipeline([("scale", MinMaxScaler()), ("mlp", tiny(**kw))])


def test_learns_far_above_chance_on_held_out_rows(data: tuple[np.ndarray, np.ndarray]) -> None:
    x, y = data
    xtr, xte, ytr, yte = train_test_split(x, y, test_size=0.3, stratify=y, random_state=0)
    model = pipeline().fit(xtr, ytr)
    assert model.score(xte, yte) > 0.85  # chance is 1/3
    assert list(model.classes_) == sorted(CLASSES)
    assert set(model.predict(xte)) <= set(CLASSES)
    proba = model.predict_proba(xte)
    assert proba.shape == (len(xte), 3)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0, atol=1e-12)


def test_same_seed_same_model_other_seed_other_model(data: tuple[np.ndarray, np.ndarray]) -> None:
    x, y = data
    a = tiny(seed=7, epochs=5).fit(x, y)
    b = tiny(seed=7, epochs=5).fit(x, y)
    c = tiny(seed=8, epochs=5).fit(x, y)
    np.testing.assert_array_equal(a.predict_proba(x), b.predict_proba(x))
    assert a.history_ == b.history_
    assert not np.array_equal(a.predict_proba(x), c.predict_proba(x))


def test_sklearn_api_clone_params_and_fitted_attributes(
    data: tuple[np.ndarray, np.ndarray],
) -> None:
    x, y = data
    est = tiny(init="normal", optimizer="rmsprop", patience=None)
    params = est.get_params()
    assert params["init"] == "normal" and params["hidden"] == (16,)
    copy = clone(est)
    assert copy is not est and copy.get_params() == params
    copy.set_params(optimizer="sgd", learning_rate=0.05)
    assert copy.optimizer == "sgd" and est.optimizer == "rmsprop"
    with pytest.raises(NotFittedError):
        copy.predict(x)
    copy.fit(x, y)
    assert copy.n_features_in_ == x.shape[1]
    assert copy.n_iter_ == 20 and len(copy.history_["loss"]) == 20
    assert "val_loss" not in copy.history_
    assert not hasattr(clone(copy), "model_")  # clone drops the fitted state
    with pytest.raises(ValueError, match="features"):
        copy.predict(x[:, :10])


def test_bad_parameters_raise_on_fit(data: tuple[np.ndarray, np.ndarray]) -> None:
    x, y = data
    for bad in ({"init": "he"}, {"optimizer": "adagrad"}, {"epochs": 0}, {"hidden": (0,)}):
        with pytest.raises(ValueError):
            tiny(**bad).fit(x, y)


def test_pipeline_cross_val_score_and_grid_search(data: tuple[np.ndarray, np.ndarray]) -> None:
    x, y = data
    cv = StratifiedKFold(3, shuffle=True, random_state=0)
    scores = cross_val_score(pipeline(epochs=10), x, y, cv=cv)
    assert scores.shape == (3,) and scores.mean() > 0.6
    grid = GridSearchCV(
        pipeline(epochs=10), {"mlp__optimizer": ["adam", "sgd"], "mlp__batch_size": [16, 64]}, cv=cv
    ).fit(x, y)
    assert len(grid.cv_results_["params"]) == 4
    assert grid.best_estimator_.named_steps["mlp"].optimizer in ("adam", "sgd")
    assert grid.score(x, y) > 0.6


def test_halving_search_with_epochs_as_the_resource(data: tuple[np.ndarray, np.ndarray]) -> None:
    x, y = data
    search = HalvingGridSearchCV(
        pipeline(),
        {"mlp__init": ["glorot_uniform", "uniform", "normal"]},
        resource="mlp__epochs",
        max_resources=18,
        min_resources=2,
        factor=3,
        cv=StratifiedKFold(2, shuffle=True, random_state=0),
    ).fit(x, y)
    assert list(search.n_resources_) == [2, 6, 18][: len(search.n_resources_)]
    assert search.best_estimator_.named_steps["mlp"].epochs == search.n_resources_[-1]


def test_early_stopping_restores_the_best_epoch() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 24)).astype(np.float32)
    y = rng.integers(0, 2, 200)  # labels unrelated to x: the validation loss soon rises
    est = MLPClassifier(hidden=(64,), epochs=300, batch_size=16, learning_rate=0.01, patience=3)
    est.fit(x, y)
    assert est.n_iter_ < 300
    assert est.n_iter_ == est.best_epoch_ + 3
    val = est.history_["val_loss"]
    assert min(val) == val[est.best_epoch_ - 1]


def test_balanced_class_weight_helps_the_rare_class(synthetic: Rows) -> None:
    x, y = synthetic(400, 24, CLASSES, seed=2)
    keep = (y != "right") | (np.cumsum(y == "right") <= 12)  # 12 "right" rows only
    x, y = x[keep], y[keep]
    rare = y == "right"
    recall = {
        cw: (tiny(epochs=15, seed=0, class_weight=cw).fit(x, y).predict(x[rare]) == "right").mean()
        for cw in (None, "balanced")
    }
    assert recall["balanced"] > recall[None] + 0.3
