"""Training the final model on the train split, evaluating it on the test split, and exporting it.

The whole model directory is assembled in a hidden staging directory beside ``MODEL_DIR`` and
published only after the ONNX parity check passed, so a failed run leaves no model under the final
name.

The final fit scales with the dataset's ``scaler.json`` (fitted on the train split by
aisra-extract, checked against the train rows) instead of fitting a scaler again, so the model
carries the scaler the dataset was published with; cross-validation and grid search
(:func:`make_pipeline`) fit one per fold.
"""

from __future__ import annotations

import csv
import io
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from sklearn.frozen import FrozenEstimator
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import MinMaxScaler

from aisra.artifact import MODEL_JSON, MODEL_ONNX
from aisra.atomic import staging_dir, write_json, write_text
from aisra.errors import AisraError
from aisra.labels import DEFAULT_VELOCITIES
from aisra.policy import OnnxPolicy
from aisra.rehearsal import REHEARSAL_NPZ
from data_tools.dataset_format import SCALER_JSON
from data_tools.recorded import recorded_laser, recorded_velocities
from data_tools.scaler import scaler_from_dict, scaler_to_dict
from training.augment_dropout import DropoutAugment, dropout_rows, invalid_fill
from training.dataset import Dataset, require_train_test, validation_groups
from training.estimator import MLPClassifier
from training.export import export_artifact, torch_probabilities
from training.metrics import classification_metrics, majority_baseline
from training.plots import plot_confusion, plot_learning_curves
from training.temporal import DEFAULT_RESET_GAP, mirror_plain, mirrored_labels

PARITY_TOLERANCE = 1e-5
TRAINING_REPORT_JSON = "report.json"  # the model directory's report, not the dataset's
CONFUSION_CSV = "confusion.csv"
CONFUSION_PNG = "confusion.png"
CURVES_PNG = "learning_curves.png"


def make_pipeline(**params: Any) -> Pipeline:
    """Min-max scaling (fitted on the rows the pipeline is fitted on) then the MLP.

    Cross-validation and grid search use it, so each fold's scaler sees that fold's rows only.
    """
    return Pipeline([("scale", MinMaxScaler()), ("mlp", MLPClassifier(**params))])


def dataset_scaler(ds: Dataset) -> MinMaxScaler:
    """The dataset's ``scaler.json`` as a fitted ``MinMaxScaler``, checked against the train rows.

    aisra-extract fitted it on exactly the train split; its width must be the rows' and its
    ``n_samples_seen`` the train split's row count, or it belongs to some other table.
    """
    path = ds.path.parent / SCALER_JSON
    train = ds.x[ds.train]
    scaler = scaler_from_dict(ds.scaler, train.shape[1], path)
    if scaler.n_samples_seen_ != len(train):
        raise AisraError(
            f"was fitted on {scaler.n_samples_seen_} rows but the train split has {len(train)}; "
            "it is not this table's train split (run aisra-extract bag again)",
            path,
        )
    return scaler


def final_pipeline(ds: Dataset, **params: Any) -> Pipeline:
    """The dataset's train-split scaler (frozen: fitting the pipeline leaves it) then the MLP."""
    frozen = FrozenEstimator(dataset_scaler(ds))
    return Pipeline([("scale", frozen), ("mlp", MLPClassifier(**params))])


def check_out_dir(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise AisraError("exists and is not a directory", out)


def parity_check(
    model_dir: Path, pipe: Pipeline, scaler: dict[str, Any], x: npt.NDArray[np.float32]
) -> dict[str, Any]:
    """onnxruntime on ``x`` against PyTorch: identical classes, probabilities within 1e-5."""
    onnx_p = OnnxPolicy(model_dir).predict_proba(x)
    torch_p = torch_probabilities(pipe["mlp"].model_, scaler, x)
    if onnx_p.shape != torch_p.shape:
        raise AisraError(
            f"onnxruntime gives shape {onnx_p.shape}, PyTorch {torch_p.shape}", model_dir
        )
    diff = float(np.abs(onnx_p.astype(np.float64) - torch_p).max()) if len(x) else 0.0
    flips = int((onnx_p.argmax(axis=1) != torch_p.argmax(axis=1)).sum())
    if flips or not diff <= PARITY_TOLERANCE:
        raise AisraError(
            f"ONNX parity check failed on {len(x)} test rows: {flips} predicted class(es) differ, "
            f"max |probability difference| {diff:.3g} (tolerance {PARITY_TOLERANCE:g}); "
            "no model written",
            model_dir,
        )
    return {"rows": len(x), "max_abs_diff": diff, "tolerance": PARITY_TOLERANCE}


def confusion_csv(confusion: list[list[int]], classes: list[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["true\\predicted", *classes])
    for name, row in zip(classes, confusion, strict=True):
        w.writerow([name, *row])
    return buf.getvalue()


def publish(staging: Path, out: Path) -> None:
    """Move a finished model directory into place (model.json last, so a half-move never checks)."""
    if not out.exists():
        os.replace(staging, out)
        return
    names = sorted(p.name for p in staging.iterdir())
    names.sort(key=lambda n: n == MODEL_JSON)
    for name in names:
        os.replace(staging / name, out / name)


def training_params(pipe: Pipeline) -> dict[str, Any]:
    mlp: MLPClassifier = pipe["mlp"]
    params = {k: v for k, v in mlp.get_params().items() if k != "verbose"}
    params["hidden"] = [int(h) for h in params["hidden"]]
    return params | {
        "estimator": "training.estimator.MLPClassifier",
        "scaler": f"the dataset's {SCALER_JSON} (MinMaxScaler fitted on the train split)",
        "epochs_run": int(mlp.n_iter_),
        "best_epoch": int(mlp.best_epoch_),
        "validation": dict(mlp.validation_),
    }


def dataset_frame(report: dict[str, Any]) -> dict[str, Any] | None:
    """The dataset's ``frame`` (aisra-extract: the grid's base frame, whether the mounting offset
    was applied, the mountings seen), as ``model.json``'s ``training.frame``; None for a dataset
    written before it was recorded."""
    frame = report.get("frame")
    if not isinstance(frame, dict):
        return None
    keys = ("grid", "base_frame", "reprojected", "mountings", "assumed_base")
    return {k: frame[k] for k in keys if k in frame}


def driven_velocities(ds: Dataset, classes: list[str]) -> dict[str, list[float]]:
    """Each class's ``[linear, angular]`` as the person drove it (the dataset's median twist of
    its train rows, :mod:`data_tools.recorded`); a class without one keeps the default."""
    recorded = recorded_velocities(ds.report)
    return {c: recorded[c] for c in classes if c in recorded}


def velocity_report(classes: list[str], driven: dict[str, list[float]]) -> dict[str, Any]:
    """The training report's ``velocities``: each class's command and where it came from."""
    return {
        c: {
            "linear": driven.get(c, list(DEFAULT_VELOCITIES[c]))[0],
            "angular": driven.get(c, list(DEFAULT_VELOCITIES[c]))[1],
            "from": "recorded" if c in driven else "default",
        }
        for c in classes
    }


def train_and_export(
    ds: Dataset,
    out: Path | str,
    params: dict[str, Any],
    progress: bool = True,
    dropout: DropoutAugment | None = None,
) -> dict[str, Any]:
    """Fit the pipeline on the train split, evaluate, export ``out``; return the report dict.

    ``dropout`` (``--augment dropout``) adds masked copies of the training rows, after the
    mirrored ones (:mod:`training.augment_dropout`); the test rows are never masked.
    """
    out = Path(out)
    check_out_dir(out)
    require_train_test(ds)
    xtr, ytr = ds.x[ds.train], ds.y[ds.train]
    xte, yte = ds.x[ds.test], ds.y[ds.test]
    params = dict(params)
    augment = params.pop("augment", None)
    reset_gap = float(params.pop("reset_gap", DEFAULT_RESET_GAP))
    fit_x, fit_y = xtr, ytr
    # Split by blocks: validate (and stop early) on whole blocks; an augmented row keeps the
    # block of the scan it was made from, so it sits on the same side.
    groups = validation_groups(ds, ds.train)
    if augment == "mirror":  # each training scan mirrored, with its class mirrored
        fit_x, fit_y = mirror_plain(xtr, ytr, ds.classes)
        if groups is not None:
            groups = np.concatenate([groups, groups[mirrored_labels(ytr, ds.classes)[1]]])
    dropout_info = None
    if dropout is not None:  # masked copies of every training row, labels unchanged
        fill = invalid_fill(ds.invalid_value, ds.report, ds.x)
        fit_x, fit_y, dropout_info = dropout_rows(fit_x, fit_y, dropout, fill)
        augment = f"{augment},dropout" if augment else "dropout"
        if groups is not None:
            groups = np.tile(groups, dropout.copies + 1)
    pipe = final_pipeline(ds, **(params | {"verbose": progress}))
    t0 = time.perf_counter()
    pipe.fit(fit_x, fit_y, mlp__groups=groups)
    fit_seconds = time.perf_counter() - t0
    mlp: MLPClassifier = pipe["mlp"]
    classes = [ds.classes[int(c)] for c in mlp.classes_]
    if len(classes) != len(ds.classes):
        raise AisraError("every class must have training rows", ds.path)
    metrics = {}
    for split, (x, y) in {"train": (xtr, ytr), "test": (xte, yte)}.items():
        proba = pipe.predict_proba(x)
        metrics[split] = classification_metrics(
            y, mlp.classes_[proba.argmax(axis=1)], classes, proba
        )
    scaler = scaler_to_dict(pipe["scale"].estimator)
    tparams = training_params(pipe) | {"kind": "mlp", "augment": augment or "none"}
    if dropout_info is not None:
        tparams["dropout"] = dropout_info
    if frame := dataset_frame(ds.report):
        tparams["frame"] = frame  # model.json: the grid is in the base frame; mountings seen
    from training.train_temporal import sequence_report

    test_pred = mlp.classes_[pipe.predict_proba(xte).argmax(axis=1)]
    sequence = {"test": sequence_report(ds, ds.test, test_pred, reset_gap)}

    def export(staging: Path) -> dict[str, Any]:
        export_artifact(
            mlp.model_,
            staging,
            classes=classes,
            beams=ds.beams,
            scaler=scaler,
            invalid_value=ds.invalid_value,
            training=tparams,
            metrics=model_json_metrics(metrics),
            dataset_sha256=ds.sha256,
            train_rows=np.asarray(xtr[:4096], dtype=np.float32),
            velocities=driven_velocities(ds, classes),
            laser=recorded_laser(ds.report),
        )
        return parity_check(staging, pipe, scaler, xte)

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
        history=mlp.history_,
    )


def model_json_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    """The headline figures of each split, as ``model.json`` keeps them."""
    return {s: {k: m[k] for k in ("n", "accuracy", "macro_f1", "loss")} for s, m in metrics.items()}


def write_model_dir(
    out: Path,
    ds: Dataset,
    classes: list[str],
    export: Callable[[Path], dict[str, Any]],
    *,
    tparams: dict[str, Any],
    fit_seconds: float,
    metrics: dict[str, Any],
    sequence: dict[str, Any],
    baseline: dict[str, Any],
    history: dict[str, Any] | None,
) -> dict[str, Any]:
    """Assemble the model directory in a hidden staging folder and publish it as ``out``.

    ``export(staging)`` writes ``model.onnx`` + ``model.json`` and returns its parity check; then
    the training report, the confusion matrix (CSV, PNG) and the learning curves (PNG, when
    there is a ``history``) join them. Returns the report.
    """
    staging = staging_dir(out)  # the usual permissions, not mkdtemp's 0700
    try:
        parity = export(staging)
        files = [MODEL_ONNX, MODEL_JSON, TRAINING_REPORT_JSON, CONFUSION_CSV, CONFUSION_PNG]
        if store_rehearsal(staging, ds):
            files.append(REHEARSAL_NPZ)
        if history is not None:
            files.append(CURVES_PNG)
        report = {
            "dataset": {
                "path": str(ds.path),
                "sha256": ds.sha256,
                "classes": classes,
                "train": ds.class_counts(ds.train),
                "test": ds.class_counts(ds.test),
            },
            "training": tparams,
            "velocities": velocity_report(classes, driven_velocities(ds, classes)),
            "fit_seconds": round(fit_seconds, 3),
            "metrics": metrics,
            "baseline": baseline,
            "sequence": sequence,
            "history": history,
            "onnx_parity": parity,
            "files": files,
        }
        confusion = metrics["test"]["confusion"]
        write_text(staging / CONFUSION_CSV, confusion_csv(confusion, classes))
        plot_confusion(confusion, classes, staging / CONFUSION_PNG)
        if history is not None:
            plot_learning_curves(history, staging / CURVES_PNG)
        write_json(staging / TRAINING_REPORT_JSON, report)
        publish(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return report


def store_rehearsal(model_dir: Path, ds: Dataset) -> bool:
    """The rehearsal buffer of an adaptable model (:mod:`training.rehearsal`, from the train
    split) beside it; False for a model that cannot adapt."""
    from aisra.adaptive_policy import not_adaptable
    from aisra.artifact import read_meta
    from training.rehearsal import build_rehearsal

    if not_adaptable(read_meta(model_dir)) is not None:
        return False
    build_rehearsal(model_dir, ds)
    return True


def validation_line(v: dict[str, Any] | None) -> str | None:
    """The summary's line on the validation slice (curves, early stopping); None without one."""
    if not v or v.get("kind") in (None, "none"):
        return None
    if v["kind"] == "blocks":
        return (
            f"validate {v['rows']} rows: {v['blocks']} of the train split's {v['of_blocks']} "
            "time blocks, held out whole"
        )
    return f"validate {v['rows']} rows: a stratified slice of the train rows"


def velocity_line(report: dict[str, Any]) -> str | None:
    """The summary's line of class commands, saying whether they are as driven or defaults."""
    v = report.get("velocities")
    if not v:
        return None
    cmds = ", ".join(f"{c} ({x['linear']:.3g}, {x['angular']:.3g})" for c, x in v.items())
    froms = {x["from"] for x in v.values()}
    where = (
        "the median of the train rows' recorded commands"
        if froms == {"recorded"}
        else "the defaults: the labels carried no velocity"
        if froms == {"default"}
        else "recorded medians, defaults where a class had no twist"
    )
    return f"commands {cmds} (m/s, rad/s): {where}"


def format_summary(report: dict[str, Any], out: Path | str) -> str:
    """The printed summary: the model beside the majority-class baseline, per-class scores."""
    t = report["training"]
    d = report["dataset"]
    m = report["metrics"]
    b = report["baseline"]
    layers = "-".join(str(h) for h in t["hidden"])
    lines = [
        f"dataset  {d['path']}: {sum(d['train'].values())} train, {sum(d['test'].values())} test "
        f"rows, classes {', '.join(d['classes'])}",
        f"model    MLP hidden {layers}, {t['optimizer']}, {t['init']}, "
        f"batch {t['batch_size']}, {t['epochs_run']}/{t['epochs']} epochs "
        f"(best {t['best_epoch']}), seed {t['seed']}, {report['fit_seconds']:.1f} s",
    ]
    if line := validation_line(t.get("validation")):
        lines.append(line)
    if line := velocity_line(report):
        lines.append(line)
    lines += [
        "",
        f"{'':28}{'accuracy':>10}{'macro-F1':>10}{'loss':>10}",
        f"{'model, test split':28}{m['test']['accuracy']:>10.4f}{m['test']['macro_f1']:>10.4f}"
        f"{m['test']['loss']:>10.4f}",
        f"{'model, train split':28}{m['train']['accuracy']:>10.4f}{m['train']['macro_f1']:>10.4f}"
        f"{m['train']['loss']:>10.4f}",
        f"{'baseline: always ' + b['class']:28}{b['accuracy']:>10.4f}{b['macro_f1']:>10.4f}",
        "",
        f"{'class':16}{'precision':>10}{'recall':>10}{'support':>9}",
    ]
    for c, s in m["test"]["per_class"].items():
        lines.append(f"{c:16}{s['precision']:>10.4f}{s['recall']:>10.4f}{s['support']:>9}")
    if "sequence" in report:
        from training.train_temporal import format_sequence_lines

        lines += format_sequence_lines(
            report["sequence"]["test"], m["test"]["accuracy"], m["test"]["macro_f1"]
        )
    p = report["onnx_parity"]
    lines += [
        "",
        f"ONNX parity: onnxruntime = PyTorch on {p['rows']} test rows "
        f"(max |Δp| {p['max_abs_diff']:.2g} ≤ {p['tolerance']:g})",
        f"wrote {Path(out)}/ ({', '.join(report['files'])})",
    ]
    return "\n".join(lines)


__all__ = [
    "PARITY_TOLERANCE",
    "TRAINING_REPORT_JSON",
    "check_out_dir",
    "dataset_scaler",
    "final_pipeline",
    "format_summary",
    "make_pipeline",
    "parity_check",
    "publish",
    "train_and_export",
]
