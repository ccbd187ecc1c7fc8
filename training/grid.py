"""Grid search over the MLP's parameters: the study's grid or one from a YAML/JSON file.

``GridSearchCV`` (exhaustive) or ``HalvingGridSearchCV`` (successive halving, with the training
rows or the epochs as the resource) over the scaler + MLP pipeline on the train split. The
results table has one row per candidate: its parameters, mean and std accuracy and loss (the shape
of the study's tables 7–9).
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml
from sklearn.experimental import enable_halving_search_cv  # noqa: F401
from sklearn.model_selection import GridSearchCV, HalvingGridSearchCV

from aisra.errors import AisraError
from training.augment_dropout import DropoutAugment, with_fill
from training.cv import check_folds, splitter, train_groups
from training.dataset import Dataset, require_train_test
from training.models import KIND_KEYS, model_pipeline
from training.parallel import joblib_progress
from training.params import PARAM_RULES, check_param
from training.temporal import DEFAULT_RESET_GAP, dataset_matrix, make_scorer, sequence_rows
from training.temporal_params import TEMPORAL_RULES, check_temporal

STUDY_GRID: dict[str, list[Any]] = {
    "epochs": [100, 150, 200],
    "init": ["glorot_uniform", "normal", "uniform"],
    "optimizer": ["adam", "rmsprop"],
    "batch_size": [32, 64, 128],
}
# The default grid of --model esn: one reservoir pass and one ridge solve per candidate.
ESN_GRID: dict[str, list[Any]] = {
    "ridge": [0.01, 1.0, 100.0],
    "leak": [0.1, 0.3, 0.7],
    "spectral_radius": [0.5, 0.9],
}
SEARCHES = ("exhaustive", "halving")
RESOURCES = ("n_samples", "epochs")
Grid = dict[str, list[Any]]


GRID_KEYS: dict[str, str] = dict(PARAM_RULES) | {
    k: v for k, v in TEMPORAL_RULES.items() if k != "augment"
}


def _checked_value(key: str, v: Any) -> Any:
    """One grid value of ``key``, normalised (``hidden`` as a tuple, ``"none"`` as null)."""
    if key == "class_weight" and v == "none":
        v = None
    if key in TEMPORAL_RULES:
        return check_temporal(key, v)
    return check_param(key, v)


def check_grid(raw: Any, source: str | Path = "grid") -> Grid:
    """A grid as ``{key: [values]}``, every key and value checked; raise :class:`AisraError`."""
    if not isinstance(raw, dict) or not raw:
        raise AisraError("a grid is a non-empty mapping of parameter name to values", source)
    grid: Grid = {}
    for key, values in raw.items():
        if key not in GRID_KEYS:
            raise AisraError(
                f"unknown grid key {key!r}; the keys are {', '.join(GRID_KEYS)}", source
            )
        values = values if isinstance(values, list) else [values]
        if not values:
            raise AisraError(f"grid key {key!r} has no values", source)
        checked = []
        for v in values:
            try:
                checked.append(_checked_value(key, v))
            except ValueError:
                raise AisraError(
                    f"grid value {v!r} for {key!r} is not valid; {key} takes {GRID_KEYS[key]}",
                    source,
                ) from None
        grid[key] = checked
    return grid


def load_grid(path: Path | str | None, kind: str = "mlp") -> Grid:
    """The grid in a YAML or JSON file (``.json`` is read as JSON), or the default grid: the
    study's (``mlp``, ``history``) or :data:`ESN_GRID`."""
    if path is None:
        return {k: list(v) for k, v in (ESN_GRID if kind == "esn" else STUDY_GRID).items()}
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise AisraError("no such grid file", p) from None
    except (OSError, UnicodeDecodeError) as e:
        raise AisraError(f"cannot read the grid file: {e}", p) from None
    try:
        raw = json.loads(text) if p.suffix == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as e:
        first = str(e).splitlines()[0]
        raise AisraError(
            f"not valid {'JSON' if p.suffix == '.json' else 'YAML'}: {first}", p
        ) from None
    return check_grid(raw, p)


def n_candidates(grid: Grid) -> int:
    return math.prod(len(v) for v in grid.values())


def make_search(
    grid: Grid,
    params: dict[str, Any],
    folds: int,
    seed: int,
    grouped: bool = False,
    search: str = "exhaustive",
    resource: str = "n_samples",
    factor: int = 3,
    kind: str = "mlp",
    class_names: list[str] | None = None,
    dropout: DropoutAugment | None = None,
) -> GridSearchCV | HalvingGridSearchCV:
    """The scikit-learn search over the pipeline; ``n_jobs=None`` so joblib's backend decides.

    A key the model ``kind`` does not take (an ESN key for the MLP, say) is refused.
    """
    unused = sorted(set(grid) - set(KIND_KEYS[kind]))
    if unused:
        raise AisraError(f"grid key(s) {', '.join(unused)} do not apply to --model {kind}")
    pipe = model_pipeline(kind, params, class_names=class_names, dropout=dropout)
    cv = splitter(folds, seed, grouped)
    if search == "exhaustive":
        return GridSearchCV(
            pipe,
            {f"mlp__{k}": v for k, v in grid.items()},
            scoring=make_scorer(float(params.get("reset_gap", DEFAULT_RESET_GAP))),
            refit=False,
            cv=cv,
            n_jobs=None,
            error_score="raise",
        )
    if search != "halving":
        raise AisraError(f"unknown search {search!r}; choose from {', '.join(SEARCHES)}")
    kwargs: dict[str, Any] = {}
    if resource == "epochs":
        epochs = grid.get("epochs", [params.get("epochs", 200)])
        grid = {k: v for k, v in grid.items() if k != "epochs"}
        kwargs = {"resource": "mlp__epochs", "max_resources": max(epochs)}
        if kind == "esn":
            raise AisraError("--resource epochs: an ESN has no epochs; use --resource n_samples")
    elif resource != "n_samples":
        raise AisraError(f"unknown resource {resource!r}; choose from {', '.join(RESOURCES)}")
    return HalvingGridSearchCV(
        pipe,
        {f"mlp__{k}": v for k, v in grid.items()} or {"mlp__seed": [params.get("seed", 0)]},
        factor=factor,
        min_resources="exhaust",
        scoring="accuracy",
        refit=False,
        cv=cv,
        n_jobs=None,
        error_score="raise",
        random_state=seed,
        **kwargs,
    )


def results_table(search: GridSearchCV | HalvingGridSearchCV) -> pd.DataFrame:
    """One row per candidate (per halving iteration): parameters, accuracy, loss, rank."""
    r = search.cv_results_
    names = [k for k in r if k.startswith("param_mlp__")]
    table = pd.DataFrame({n.removeprefix("param_mlp__"): list(r[n]) for n in names})
    multi = "mean_test_accuracy" in r
    acc = "test_accuracy" if multi else "test_score"
    table["mean_accuracy"] = r[f"mean_{acc}"]
    table["std_accuracy"] = r[f"std_{acc}"]
    if multi:
        table["mean_loss"] = -np.asarray(r["mean_test_loss"])
        table["std_loss"] = r["std_test_loss"]
        for key in ("macro_f1", "decision_accuracy", "decision_macro_f1", "persistence_accuracy"):
            if f"mean_test_{key}" in r:
                table[f"mean_{key}"] = r[f"mean_test_{key}"]
    table["mean_fit_seconds"] = r["mean_fit_time"]
    if "iter" in r:
        table["iteration"] = r["iter"]
        table["n_resources"] = r["n_resources"]
    table["rank"] = r[f"rank_{acc}"]
    for col in table.columns:
        if table[col].map(lambda v: isinstance(v, tuple)).any():
            table[col] = table[col].map(lambda v: ",".join(map(str, v)))
    return table


def best_params(search: GridSearchCV | HalvingGridSearchCV) -> dict[str, Any]:
    r = search.cv_results_
    multi = "mean_test_accuracy" in r
    scores = np.asarray(r["mean_test_accuracy" if multi else "mean_test_score"], dtype=float)
    if "iter" in r:  # halving: the best of the last iteration
        last = np.asarray(r["iter"]) == np.max(r["iter"])
        scores = np.where(last, scores, -np.inf)
    best = int(np.nanargmax(scores))
    out = {k.removeprefix("mlp__"): v for k, v in r["params"][best].items()}
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in out.items()} | {
        "mean_accuracy": float(scores[best])
    }


def run_grid(
    ds: Dataset,
    params: dict[str, Any],
    grid: Grid,
    folds: int = 3,
    seed: int = 0,
    grouped: bool = False,
    search: str = "exhaustive",
    resource: str = "n_samples",
    factor: int = 3,
    progress: bool = True,
    kind: str = "mlp",
    dropout: DropoutAugment | None = None,
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Search ``grid`` on the train split; returns the results table and the best parameters.

    The rows go in time order with their recording and time (:mod:`training.temporal`).
    ``dropout`` (``--augment dropout``) masks each fold's training part only
    (:class:`training.augment_dropout.DropoutPipeline`).
    """
    require_train_test(ds)
    rows = sequence_rows(ds, ds.train)
    x, y = dataset_matrix(ds, rows), ds.y[rows]
    groups = train_groups(ds, grouped)
    if groups is not None:
        groups = ds.groups[rows]  # type: ignore[index]
    check_folds(y, ds.classes, folds, groups, "train")
    searcher = make_search(
        grid,
        params,
        folds,
        seed,
        grouped,
        search,
        resource,
        factor,
        kind,
        list(ds.classes),
        with_fill(dropout, ds),
    )
    total = n_candidates(grid) * folds if search == "exhaustive" else None
    with joblib_progress(total, "grid fits", disable=not progress):
        fit_search(searcher, x, y, groups)
    return results_table(searcher), best_params(searcher)


def fit_search(
    searcher: GridSearchCV | HalvingGridSearchCV,
    x: Any,
    y: Any,
    groups: Any = None,
) -> GridSearchCV | HalvingGridSearchCV:
    """``searcher.fit`` without scikit-learn's warning about non-finite test scores.

    The decision-point columns are NaN for a fold with no decision point (a shuffled or very
    short fold); that is what NaN means there, and the results table shows it. The refit
    metric, accuracy, is always finite.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="One or more of the test scores are non-finite")
        searcher.fit(x, y, groups=groups)
    return searcher


__all__ = [
    "ESN_GRID",
    "GRID_KEYS",
    "RESOURCES",
    "SEARCHES",
    "STUDY_GRID",
    "best_params",
    "check_grid",
    "fit_search",
    "load_grid",
    "make_search",
    "n_candidates",
    "results_table",
    "run_grid",
]
