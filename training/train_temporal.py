"""Training, evaluating and exporting a model with memory (``aisra-train --model history|esn``).

As :func:`training.train.train_and_export` for the MLP, with the rows in time order: the train
split's recordings are rebuilt from ``bag`` and ``stamp_ns`` and fed as sequences; the test split
likewise, each test segment starting from a fresh state (:mod:`training.temporal`). The scaler is
the dataset's train-split ``scaler.json``. The export is the one-step graph with its state
(:mod:`training.temporal_export`), checked step by step over every test sequence.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.errors import AisraError
from data_tools.recorded import recorded_laser
from data_tools.scaler import scaler_to_dict
from training.augment_dropout import DropoutAugment, with_fill
from training.dataset import Dataset, require_train_test
from training.metrics import classification_metrics, majority_baseline
from training.models import model_pipeline
from training.temporal import dataset_matrix, report_metrics, sequence_rows
from training.temporal_export import export_step_artifact, sequence_parity
from training.train import (
    check_out_dir,
    dataset_scaler,
    driven_velocities,
    model_json_metrics,
    velocity_line,
    write_model_dir,
)


def sequence_report(
    ds: Dataset, mask: npt.NDArray[np.bool_], pred: npt.NDArray[np.int64], reset_gap: float
) -> dict[str, float]:
    """Decision-point metrics and the persistence baseline of predictions ``pred`` (label codes,
    for the rows of ``mask`` in dataset order)."""
    rows = np.flatnonzero(mask)
    ordered = sequence_rows(ds, mask)
    where = {int(r): i for i, r in enumerate(rows)}
    take = np.array([where[int(r)] for r in ordered], dtype=np.intp)
    X = dataset_matrix(ds, ordered)
    labels = np.arange(len(ds.classes))
    return report_metrics(X, ds.y[ordered], np.asarray(pred)[take], labels, reset_gap)


def _training_params(kind: str, est: Any) -> dict[str, Any]:
    params = {
        k: (list(v) if isinstance(v, tuple) else v)
        for k, v in est.get_params().items()
        if k not in ("verbose", "class_names")
    }
    out = params | {
        "kind": kind,
        "estimator": f"{type(est).__module__}.{type(est).__name__}",
        "scaler": "the dataset's scaler.json (MinMaxScaler fitted on the train split)",
    }
    if hasattr(est, "n_iter_"):
        out |= {"epochs_run": int(est.n_iter_), "best_epoch": int(est.best_epoch_)}
    if hasattr(est, "validation_"):  # the history MLP: a stratified slice of its rows
        out["validation"] = dict(est.validation_)
    if hasattr(est, "temperature_"):
        out |= {"temperature": float(est.temperature_), "states_fitted": est.n_states_fitted_}
    return out


def train_and_export_temporal(
    ds: Dataset,
    out: Path | str,
    kind: str,
    params: dict[str, Any],
    progress: bool = True,
    dropout: DropoutAugment | None = None,
) -> dict[str, Any]:
    """Fit ``kind`` on the train split's sequences, evaluate, export ``out``; the report dict.

    ``dropout`` (``--augment dropout``) adds masked copies of the training sequences, one
    persistent mask sequence per segment (:func:`training.augment_dropout.dropout_sequences`);
    the test rows are never masked."""
    out = Path(out)
    check_out_dir(out)
    require_train_test(ds)
    scaler = scaler_to_dict(dataset_scaler(ds))
    rows_tr, rows_te = sequence_rows(ds, ds.train), sequence_rows(ds, ds.test)
    Xtr, ytr = dataset_matrix(ds, rows_tr), ds.y[rows_tr]
    Xte, yte = dataset_matrix(ds, rows_te), ds.y[rows_te]
    if kind != "esn":
        params = params | {"verbose": progress}
    pipe = model_pipeline(
        kind, params, class_names=ds.classes, scaler=scaler, dropout=with_fill(dropout, ds)
    )
    t0 = time.perf_counter()
    pipe.fit(Xtr, ytr)
    fit_seconds = time.perf_counter() - t0
    est = pipe["mlp"]
    classes = [ds.classes[int(c)] for c in est.classes_]
    if len(classes) != len(ds.classes):
        raise AisraError("every class must have training rows", ds.path)
    metrics: dict[str, Any] = {}
    sequence: dict[str, Any] = {}
    labels = np.arange(len(ds.classes))
    for split, (X, y) in {"train": (Xtr, ytr), "test": (Xte, yte)}.items():
        proba = pipe.predict_proba(X)
        pred = est.classes_[proba.argmax(axis=1)]
        metrics[split] = classification_metrics(y, pred, classes, proba)
        sequence[split] = report_metrics(X, y, pred, labels, float(est.reset_gap))
    tparams = _training_params(kind, est)
    if dropout is not None:
        aug = tparams.get("augment")
        tparams["augment"] = f"{aug},dropout" if aug and aug != "none" else "dropout"
        tparams["dropout"] = pipe.dropout_info_

    def export(staging: Path) -> dict[str, Any]:
        export_step_artifact(
            kind,
            est,
            staging,
            classes=classes,
            beams=ds.beams,
            scaler=scaler,
            invalid_value=ds.invalid_value,
            training=tparams,
            metrics=model_json_metrics(metrics) | {f"{s}_sequence": v for s, v in sequence.items()},
            dataset_sha256=ds.sha256,
            velocities=driven_velocities(ds, classes),
            laser=recorded_laser(ds.report),
        )
        return sequence_parity(staging, pipe, kind, Xte)

    return write_model_dir(
        out,
        ds,
        classes,
        export,
        tparams=tparams,
        fit_seconds=fit_seconds,
        metrics=metrics,
        sequence=sequence,
        baseline=majority_baseline(ytr, yte, classes),
        history=getattr(est, "history_", None),
    )


def format_sequence_lines(seq: dict[str, float], model_acc: float, model_f1: float) -> list[str]:
    """The report's decision-point table (test split)."""

    def f(v: float) -> str:
        return f"{v:>10.4f}" if v == v else f"{'—':>10}"

    return [
        "",
        f"{'test split, by where':28}{'accuracy':>10}{'macro-F1':>10}",
        f"{'model, all scans':28}{f(model_acc)}{f(model_f1)}",
        f"{'model, decision points':28}{f(seq['decision_accuracy'])}{f(seq['decision_macro_f1'])}",
        f"{'model, ±2 scans of one':28}{f(seq['near_decision_accuracy'])}"
        f"{f(seq['near_decision_macro_f1'])}",
        f"{'persistence, all scans':28}{f(seq['persistence_accuracy'])}"
        f"{f(seq['persistence_macro_f1'])}",
        f"{'persistence, ±2 scans':28}{f(seq['persistence_near_decision_accuracy'])}"
        f"{f(seq.get('persistence_near_decision_macro_f1', float('nan')))}",
        f"(decision points: {seq['decision_share']:.1%} of the test scans; persistence copies "
        "the previous scan's label and is wrong at every decision point)",
    ]


def format_temporal_summary(report: dict[str, Any], out: Path | str) -> str:
    t = report["training"]
    d = report["dataset"]
    m = report["metrics"]
    b = report["baseline"]
    if t["kind"] == "esn":
        model = (
            f"ESN {t['units']} units, leak {t['leak']:g}, ρ {t['spectral_radius']:g}, "
            f"input ×{t['input_scaling']:g}, density {t['density']:g}, ridge {t['ridge']:g}, "
            f"washout {t['washout']}, pool {t['pool']}, seed {t['seed']}, "
            f"{report['fit_seconds']:.1f} s"
        )
    else:
        layers = "-".join(str(h) for h in t["hidden"])
        model = (
            f"history window {t['window']} ({t['features']}), MLP hidden {layers}, "
            f"{t['epochs_run']}/{t['epochs']} epochs (best {t['best_epoch']}), seed {t['seed']}, "
            f"{report['fit_seconds']:.1f} s"
        )
    lines = [
        f"dataset  {d['path']}: {sum(d['train'].values())} train, {sum(d['test'].values())} test "
        f"rows, classes {', '.join(d['classes'])}",
        f"model    {model}",
        *filter(None, [velocity_line(report)]),
        "",
        f"{'':28}{'accuracy':>10}{'macro-F1':>10}{'loss':>10}",
        f"{'model, test split':28}{m['test']['accuracy']:>10.4f}{m['test']['macro_f1']:>10.4f}"
        f"{m['test']['loss']:>10.4f}",
        f"{'model, train split':28}{m['train']['accuracy']:>10.4f}{m['train']['macro_f1']:>10.4f}"
        f"{m['train']['loss']:>10.4f}",
        f"{'baseline: always ' + b['class']:28}{b['accuracy']:>10.4f}{b['macro_f1']:>10.4f}",
    ]
    lines += format_sequence_lines(
        report["sequence"]["test"], m["test"]["accuracy"], m["test"]["macro_f1"]
    )
    p = report["onnx_parity"]
    lines += [
        "",
        f"ONNX step parity: onnxruntime = reference on {p['rows']} test steps in "
        f"{p['sequences']} sequences (longest {p['longest_sequence']}), state carried "
        f"(max |Δp| {p['max_abs_diff']:.2g} ≤ {p['tolerance']:g})",
        f"wrote {Path(out)}/ ({', '.join(report['files'])})",
    ]
    return "\n".join(lines)


__all__ = [
    "format_sequence_lines",
    "format_temporal_summary",
    "sequence_report",
    "train_and_export_temporal",
]
