"""``aisra-train``: train and export a model, cross-validate, or grid-search, from a dataset.

aisra-train DATASET -o MODEL_DIR        (same as: aisra-train train DATASET -o MODEL_DIR)
aisra-train cv DATASET [-o OUT_DIR]
aisra-train grid DATASET -o OUT_DIR [--grid FILE] [--search halving] [--export MODEL_DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from aisra.atomic import write_json, write_text
from aisra.cli import add_command, positive_int, run_cli
from aisra.errors import AisraError
from training.augment_dropout import (
    AUGMENT_PARTS,
    DEFAULT_DROPOUT_PROFILE,
    DropoutAugment,
    dropout_summary,
    parse_augment,
)
from training.esn import ESNClassifier
from training.models import KIND_KEYS, MODEL_KINDS
from training.nets import INITS
from training.params import OPTIMIZERS, PARAM_RULES, check_param, hidden_arg
from training.temporal import DEFAULT_RESET_GAP
from training.temporal_params import HISTORY_FEATURES, TEMPORAL_RULES, check_temporal

DEFAULT_PATIENCE = 10  # --study: None (the study trained all epochs)

COMMANDS = ("train", "cv", "grid", "rehearsal")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", type=Path, help="dataset directory (or its .csv/.parquet file)")
    m = p.add_argument_group("model")
    m.add_argument("--hidden", type=hidden_arg, default=[184, 184], help="layer sizes (184,184)")
    m.add_argument("--init", choices=INITS, default="glorot_uniform")
    m.add_argument("--optimizer", choices=OPTIMIZERS, default="adam")
    m.add_argument("--lr", type=float, default=None, help="learning rate (Keras default)")
    m.add_argument("--batch-size", type=positive_int, default=64)
    m.add_argument("--epochs", type=positive_int, default=200)
    m.add_argument("--class-weight", choices=("none", "balanced"), default="none")
    m.add_argument(
        "--patience",
        type=positive_int,
        default=DEFAULT_PATIENCE,
        help=f"early stopping: stop after this many epochs without a better validation loss and "
        f"keep the best epoch's weights ({DEFAULT_PATIENCE})",
    )
    m.add_argument(
        "--study",
        action="store_true",
        help="the 2019 study's exact setting: no early stopping (all --epochs run)",
    )
    m.add_argument(
        "--validation-fraction",
        type=float,
        default=None,
        help="share of training rows held out for validation curves/early stopping "
        "(default 0.1 for train, 0 for cv/grid)",
    )
    m.add_argument("--threads", type=positive_int, default=1, help="torch threads per fit (1)")
    _temporal(p)
    g = p.add_argument_group("run")
    g.add_argument("--seed", type=int, default=0, help="seed: same seed, same metrics (0)")


def _temporal(p: argparse.ArgumentParser) -> None:
    k = p.add_argument_group("model kind, memory and augmentation (docs/reference/training.md)")
    k.add_argument(
        "--model",
        choices=MODEL_KINDS,
        default="mlp",
        help="mlp: one scan; history: this scan and --window previous ones; esn: an echo state "
        "network (mlp)",
    )
    k.add_argument(
        "--augment",
        default="none",
        metavar="none|" + ",".join(AUGMENT_PARTS),
        help="mirror: add mirrored scans; dropout: add scans with the invalid returns of "
        "--dropout-profile or --masks (train, cv, grid; every --model; in cv and grid only each "
        "fold's training part); both: mirror,dropout",
    )
    k.add_argument(
        "--dropout-profile",
        default=DEFAULT_DROPOUT_PROFILE,
        metavar="NAME|PATH",
        help=f"laser profile the dropout masks are drawn from ({DEFAULT_DROPOUT_PROFILE})",
    )
    k.add_argument(
        "--masks",
        default=None,
        metavar="LIB.npz",
        help="draw the dropout masks from this mask library of real scans (aisra-extract "
        "masks) instead of --dropout-profile",
    )
    k.add_argument(
        "--dropout-copies",
        type=positive_int,
        default=1,
        help="masked copies of each training scan (1)",
    )
    k.add_argument(
        "--reset-gap",
        type=float,
        default=DEFAULT_RESET_GAP,
        help=f"seconds between two scans that start a new sequence ({DEFAULT_RESET_GAP:g})",
    )
    k.add_argument("--window", type=positive_int, default=2, help="history: previous scans (2)")
    k.add_argument("--features", choices=HISTORY_FEATURES, default="stack", help="history")
    e = p.add_argument_group("echo state network (--model esn)")
    defaults = ESNClassifier().get_params()
    for name, typ in ESN_OPTIONS.items():
        e.add_argument(
            "--" + name.replace("_", "-"),
            type=typ,
            default=defaults[name],
            help=f"{TEMPORAL_RULES[name]} ({defaults[name]})",
        )


def _pool(text: str) -> int | None:
    return None if text in ("0", "none") else positive_int(text)


ESN_OPTIONS: dict[str, Any] = {
    "units": positive_int,
    "leak": float,
    "spectral_radius": float,
    "input_scaling": float,
    "bias_scaling": float,
    "density": float,
    "ridge": float,
    "washout": int,
    "pool": _pool,
    "noise": float,
}


def _parallel(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("parallel")
    g.add_argument("--jobs", type=positive_int, default=1, help="parallel fits with joblib (1)")
    g.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS|local",
        help="run the fits on a Dask cluster (address) or a LocalCluster started here",
    )
    g.add_argument("--folds", type=positive_int, default=None)
    g.add_argument(
        "--groups",
        choices=("none", "blocks"),
        default="none",
        help="blocks: keep the dataset's time blocks whole (StratifiedGroupKFold)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="aisra-train",
        description="Train the LiDAR MLP on an aisra-extract dataset, cross-validate it, "
        "grid-search it, and export the ONNX model artifact.",
        epilog="'aisra-train DATASET -o MODEL_DIR' is short for 'aisra-train train DATASET -o "
        "MODEL_DIR'. See docs/reference/training.md.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    t = add_command(
        sub, "train", cmd_train, help="train on the train split, test, export MODEL_DIR"
    )
    _common(t)
    t.add_argument("-o", "--out", type=Path, required=True, metavar="MODEL_DIR")
    c = add_command(sub, "cv", cmd_cv, help="k-fold cross-validation on the train split (10 folds)")
    _common(c)
    _parallel(c)
    c.add_argument("-o", "--out", type=Path, default=None, metavar="OUT_DIR")
    s = add_command(sub, "grid", cmd_grid, help="grid search on the train split (3 folds)")
    _common(s)
    _parallel(s)
    s.add_argument("-o", "--out", type=Path, required=True, metavar="OUT_DIR")
    s.add_argument("--grid", type=Path, default=None, help="YAML or JSON grid (study's grid)")
    s.add_argument("--search", choices=("exhaustive", "halving"), default="exhaustive")
    s.add_argument("--resource", choices=("n_samples", "epochs"), default="n_samples")
    s.add_argument("--factor", type=positive_int, default=3, help="halving factor (3)")
    s.add_argument("--export", type=Path, default=None, metavar="MODEL_DIR")
    r = add_command(
        sub,
        "rehearsal",
        cmd_rehearsal,
        help="store a rehearsal buffer with an adaptable model (train scans, readout features)",
    )
    r.add_argument("dataset", metavar="DATASET", help="the model's dataset (its train split)")
    r.add_argument("--model", type=Path, required=True, metavar="MODEL_DIR")
    r.add_argument("--size", type=positive_int, default=256, help="scans kept (256)")
    r.add_argument("--seed", type=int, default=0)
    return parser


FLAGS = {"learning_rate": "--lr", "n_threads": "--threads"}


def model_params(args: argparse.Namespace, validation_fraction: float) -> dict[str, Any]:
    """The MLP's parameters from the options, checked by ``training.params``."""
    vf = args.validation_fraction if args.validation_fraction is not None else validation_fraction
    params = {
        "hidden": list(args.hidden),
        "init": args.init,
        "optimizer": args.optimizer,
        "learning_rate": args.lr,
        "batch_size": args.batch_size,
        "epochs": args.epochs,
        "class_weight": None if args.class_weight == "none" else args.class_weight,
        "patience": None if args.study else args.patience,
        "validation_fraction": vf,
        "seed": args.seed,
        "n_threads": args.threads,
    }
    for key in PARAM_RULES:
        try:
            check_param(key, params[key])
        except ValueError as e:
            flag = FLAGS.get(key, "--" + key.replace("_", "-"))
            raise AisraError(f"{flag}: {e}") from None
    kind = getattr(args, "model", "mlp")
    temporal = {
        "augment": "mirror" if "mirror" in augment_parts(args) else None,
        "reset_gap": args.reset_gap,
        "window": args.window,
        "features": args.features,
    } | {name: getattr(args, name) for name in ESN_OPTIONS}
    for key, value in temporal.items():
        try:
            check_temporal(key, value)
        except ValueError as e:
            raise AisraError(f"--{key.replace('_', '-')}: {e}") from None
    return {k: v for k, v in (params | temporal).items() if k in KIND_KEYS[kind]}


def augment_parts(args: argparse.Namespace) -> tuple[str, ...]:
    """``--augment`` as its parts."""
    try:
        return parse_augment(args.augment)
    except ValueError as e:
        raise AisraError(str(e)) from None


def dropout_augment(args: argparse.Namespace) -> DropoutAugment | None:
    """The ``--augment dropout`` settings (None without it); the masks' seed is ``--seed``."""
    if "dropout" not in augment_parts(args):
        if getattr(args, "masks", None):
            raise AisraError("--masks needs --augment dropout")
        return None
    if getattr(args, "masks", None):
        return DropoutAugment.from_library(args.masks, args.seed, args.dropout_copies)
    return DropoutAugment.from_profile(args.dropout_profile, args.seed, args.dropout_copies)


def cmd_train(args: argparse.Namespace) -> int:
    from training.dataset import load_dataset
    from training.train import format_summary, train_and_export

    dropout = dropout_augment(args)
    ds = load_dataset(args.dataset)
    params = model_params(args, 0.1)
    if args.model != "mlp":
        from training.train_temporal import format_temporal_summary, train_and_export_temporal

        report = train_and_export_temporal(
            ds, args.out, args.model, params, not args.quiet, dropout=dropout
        )
        print(format_temporal_summary(report, args.out))
        return 0
    report = train_and_export(ds, args.out, params, progress=not args.quiet, dropout=dropout)
    print(format_summary(report, args.out))
    return 0


def cmd_rehearsal(args: argparse.Namespace) -> int:
    from training.dataset import load_dataset
    from training.rehearsal import build_rehearsal

    path, n = build_rehearsal(args.model, load_dataset(args.dataset), args.size, args.seed)
    print(json.dumps({"wrote": str(path), "scans": n}))
    return 0


def cmd_cv(args: argparse.Namespace) -> int:
    from training.cv import format_cv, run_cv
    from training.dataset import load_dataset
    from training.parallel import fit_backend

    dropout = dropout_augment(args)
    ds = load_dataset(args.dataset)
    with fit_backend(args.jobs, args.scheduler) as where:
        result = run_cv(
            ds,
            model_params(args, 0.0),
            folds=args.folds or 10,
            grouped=args.groups == "blocks",
            seed=args.seed,
            progress=not args.quiet,
            kind=args.model,
            dropout=dropout,
        )
    result["ran_on"] = where
    print(format_cv(result))
    if args.out is not None:
        import pandas as pd

        write_json(args.out / "cv.json", result)
        write_text(args.out / "cv_folds.csv", pd.DataFrame(result["per_fold"]).to_csv(index=False))
        print(f"wrote {args.out}/ (cv.json, cv_folds.csv)")
    return 0


def cmd_grid(args: argparse.Namespace) -> int:
    from training.dataset import load_dataset
    from training.grid import load_grid, n_candidates, run_grid
    from training.parallel import fit_backend
    from training.train import check_out_dir, format_summary, train_and_export

    grid = load_grid(args.grid, args.model)
    dropout = dropout_augment(args)
    ds = load_dataset(args.dataset)
    if args.export is not None:
        check_out_dir(args.export)
    params = model_params(args, 0.0)
    folds = args.folds or 3
    with fit_backend(args.jobs, args.scheduler) as where:
        table, best = run_grid(
            ds,
            params,
            grid,
            folds=folds,
            seed=args.seed,
            grouped=args.groups == "blocks",
            search=args.search,
            resource=args.resource,
            factor=args.factor,
            progress=not args.quiet,
            kind=args.model,
            dropout=dropout,
        )
    shown = table.drop(columns=["mean_fit_seconds"])
    print(shown.to_string(index=False, float_format=lambda v: f"{v:.4f}"))
    summary = {
        "dataset": {"path": str(ds.path), "sha256": ds.sha256},
        "search": args.search,
        "resource": args.resource if args.search == "halving" else None,
        "folds": folds,
        "seed": args.seed,
        "candidates": n_candidates(grid),
        "grid": {k: [list(v) if isinstance(v, tuple) else v for v in vs] for k, vs in grid.items()},
        "base_params": params,
        "dropout": None if dropout is None else dropout_summary(dropout),
        "best_params": best,
        "ran_on": where,
    }
    write_text(args.out / "grid_results.csv", table.to_csv(index=False))
    write_json(args.out / "best_params.json", summary)
    print(f"best: {json.dumps(best)}")
    print(f"wrote {args.out}/ (grid_results.csv, best_params.json)")
    if args.export is not None:
        chosen = {k: v for k, v in best.items() if k != "mean_accuracy"}
        final = model_params(args, 0.1) | chosen
        if args.model != "mlp":
            from training.train_temporal import format_temporal_summary, train_and_export_temporal

            report = train_and_export_temporal(
                ds, args.export, args.model, final, not args.quiet, dropout=dropout
            )
            print(format_temporal_summary(report, args.export))
            return 0
        report = train_and_export(ds, args.export, final, progress=not args.quiet, dropout=dropout)
        print(format_summary(report, args.export))
    return 0


def _argv(argv: list[str] | None) -> list[str]:
    args = list(sys.argv[1:] if argv is None else argv)
    first = next((a for a in args if not a.startswith("-")), None)
    if args and first not in COMMANDS and not {"-h", "--help"} & set(args[:1]):
        args = ["train", *args]
    return args


def main(argv: list[str] | None = None) -> int:
    return run_cli(build_parser(), argv=_argv(argv))


if __name__ == "__main__":
    sys.exit(main())
