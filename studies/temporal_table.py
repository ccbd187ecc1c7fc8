"""The memory table: every model kind, with and without mirroring, on the same block folds.

``python -m studies.temporal_table DATASET… [--folds 4] [--out table.json]``

For each dataset (an ``aisra-extract`` directory, split with ``--split blocks``), all its rows
(train and test) in time order are cross-validated with ``StratifiedGroupKFold`` over the
dataset's time blocks, one fold assignment for every row of the table: the majority class, the
persistence baseline (the previous scan's label within the segment), a plain scikit-learn
``MLPClassifier((184, 184))`` on min-max scaled scans, and ``aisra-train``'s three kinds (mlp,
history, esn) each without and with ``--augment mirror``. Each cell is the mean over the folds of
accuracy and macro-F1 overall, at decision points (a change of label) and within ±2 scans of one,
and the mean fit time. The test fold's rows are whole blocks, so each temporal model starts
afresh at each held-out block (a gap longer than ``reset_gap``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.model_selection import StratifiedGroupKFold

from training.dataset import load_dataset
from training.models import model_pipeline
from training.temporal import (
    dataset_matrix,
    segment_starts,
    sequence_metrics,
    sequence_rows,
    split_meta,
)

KEYS = (
    "accuracy",
    "macro_f1",
    "decision_accuracy",
    "decision_macro_f1",
    "near_decision_accuracy",
    "near_decision_macro_f1",
)
MLP = {"hidden": (184, 184), "epochs": 200, "patience": 10, "seed": 0}
ESN = {"units": 400, "leak": 0.3, "spectral_radius": 0.9, "washout": 10, "pool": 36, "ridge": 1.0}
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "mlp": ("mlp", MLP),
    "mlp + mirror": ("mlp", MLP | {"augment": "mirror"}),
    "history": ("history", MLP | {"window": 2}),
    "history + mirror": ("history", MLP | {"window": 2, "augment": "mirror"}),
    "history diff": ("history", MLP | {"window": 2, "features": "diff"}),
    "esn": ("esn", ESN),
    "esn + mirror": ("esn", ESN | {"augment": "mirror"}),
}


def _sk_mlp(X: np.ndarray, y: np.ndarray, Xt: np.ndarray) -> np.ndarray:
    from sklearn.neural_network import MLPClassifier
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import MinMaxScaler

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = make_pipeline(MinMaxScaler(), MLPClassifier((184, 184), random_state=0))
        m.fit(split_meta(X)[0], y)
    result: np.ndarray = m.predict(split_meta(Xt)[0])
    return result


def measure(path: Path, folds: int, seed: int, only: list[str] | None) -> dict[str, Any]:
    ds = load_dataset(path)
    rows = sequence_rows(ds, np.ones(len(ds.y), dtype=bool))
    X, y = dataset_matrix(ds, rows), ds.y[rows]
    assert ds.groups is not None, "the dataset needs a block column (aisra-extract --split blocks)"
    groups = ds.groups[rows]
    n_groups = len(np.unique(groups))
    folds = min(folds, n_groups)
    splits = list(StratifiedGroupKFold(folds, shuffle=True, random_state=seed).split(X, y, groups))
    labels = np.arange(len(ds.classes))
    table: dict[str, dict[str, list[float]]] = {}

    def add(name: str, te: np.ndarray, pred: np.ndarray, seconds: float) -> None:
        _, rec, t = split_meta(X[te])
        m = sequence_metrics(y[te], pred, segment_starts(rec, t, 1.0), labels)
        cell = table.setdefault(name, {k: [] for k in (*KEYS, "fit_seconds")})
        for k in KEYS:
            cell[k].append(m[k])
        cell["fit_seconds"].append(seconds)
        if name == "majority":  # the persistence baseline on the same rows
            pers = table.setdefault("persistence", {k: [] for k in (*KEYS, "fit_seconds")})
            pers["accuracy"].append(m["persistence_accuracy"])
            pers["macro_f1"].append(m["persistence_macro_f1"])
            pers["decision_accuracy"].append(0.0)  # wrong at every change, by construction
            pers["decision_macro_f1"].append(0.0)
            pers["near_decision_accuracy"].append(m["persistence_near_decision_accuracy"])
            pers["near_decision_macro_f1"].append(m["persistence_near_decision_macro_f1"])
            pers["fit_seconds"].append(0.0)

    for tr, te in splits:
        majority = np.bincount(y[tr], minlength=len(labels)).argmax()
        add("majority", te, np.full(len(te), majority), 0.0)
        if not only or "sklearn MLP" in only:
            t0 = time.perf_counter()
            add("sklearn MLP (184,184)", te, _sk_mlp(X[tr], y[tr], X[te]), time.perf_counter() - t0)
        for name, (kind, params) in VARIANTS.items():
            if only and name not in only:
                continue
            pipe = model_pipeline(kind, params, class_names=ds.classes)
            t0 = time.perf_counter()
            try:
                pipe.fit(X[tr], y[tr])
            except ValueError as e:
                print(f"{path.name} {name}: {e}", file=sys.stderr)
                continue
            seconds = time.perf_counter() - t0
            add(name, te, pipe.predict(X[te]), seconds)
    summary = {
        name: {k: float(np.nanmean(v)) for k, v in cell.items()} for name, cell in table.items()
    }
    return {
        "dataset": str(path),
        "rows": len(y),
        "classes": ds.classes,
        "folds": folds,
        "blocks": n_groups,
        "decision_share": float(
            np.mean(np.r_[False, (y[1:] != y[:-1])] & ~segment_starts(*split_meta(X)[1:], 1.0))
        ),
        "models": summary,
    }


def markdown(result: dict[str, Any]) -> str:
    head = "| model | acc | F1 | acc @ decision | F1 @ decision | acc ±2 | F1 ±2 | fit s |"
    lines = [
        f"**{Path(result['dataset']).name}**: {result['rows']} scans, {len(result['classes'])} "
        f"classes, {result['folds']} block folds, decision points "
        f"{result['decision_share']:.1%} of the scans",
        "",
        head,
        "|" + "---|" * 8,
    ]
    for name, m in result["models"].items():

        def f(k: str, m: dict[str, float] = m) -> str:
            v = m.get(k)
            return "—" if v is None or v != v else f"{v:.3f}"

        fit = m.get("fit_seconds")
        lines.append(
            f"| {name} | {f('accuracy')} | {f('macro_f1')} | {f('decision_accuracy')} | "
            f"{f('decision_macro_f1')} | {f('near_decision_accuracy')} | "
            f"{f('near_decision_macro_f1')} | {'—' if fit is None else f'{fit:.2f}'} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m studies.temporal_table")
    p.add_argument("datasets", nargs="+", type=Path)
    p.add_argument("--folds", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--only", action="append", help="run only these variants (repeatable)")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    results = []
    for d in args.datasets:
        r = measure(d, args.folds, args.seed, args.only)
        results.append(r)
        print(markdown(r))
        print()
    if args.out is not None:
        args.out.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
