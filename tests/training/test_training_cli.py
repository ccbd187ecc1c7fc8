"""``aisra-train``: train/export, cv and grid through ``training.cli.main``, good and bad inputs."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from aisra.artifact import check_artifact
from aisra.policy import OnnxPolicy
from training import train as train_module
from training.cli import main
from training.dataset import load_dataset

MakeDataset = Callable[..., Path]


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_train_exports_a_model_that_onnxruntime_reproduces(
    dataset_dir: Path, tmp_path: Path, tiny_args: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "model"
    code, stdout, err = run([str(dataset_dir), "-o", str(out), *tiny_args], capsys)
    assert code == 0, err
    assert err == ""  # --quiet: no progress bars
    meta, _ = check_artifact(out)
    ds = load_dataset(dataset_dir)
    assert meta.classes == ["forward", "left", "right"]
    assert meta.beams == 24 and meta.invalid_value == "range_max"
    assert meta.dataset_sha256 == ds.sha256
    assert meta.training["hidden"] == [16] and meta.training["epochs"] == 25
    assert meta.metrics["test"]["accuracy"] > 0.8  # chance is 1/3
    # The scaler inside the graph is the train split's, as in the dataset's scaler.json.
    np.testing.assert_allclose(
        meta.scaler["data_min"], json.loads((dataset_dir / "scaler.json").read_text())["data_min"]
    )
    # onnxruntime on the raw test ranges gives the test predictions the report counts.
    policy = OnnxPolicy(out)
    proba = policy.predict_proba(ds.x[ds.test])
    np.testing.assert_allclose(proba.sum(axis=1), 1.0, atol=1e-5)
    pred = proba.argmax(axis=1)
    report = json.loads((out / "report.json").read_text())
    test = report["metrics"]["test"]
    assert test["accuracy"] == pytest.approx((pred == ds.y[ds.test]).mean())
    confusion = np.zeros((3, 3), dtype=int)
    np.add.at(confusion, (ds.y[ds.test], pred), 1)
    assert test["confusion"] == confusion.tolist()
    with open(out / "confusion.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["true\\predicted", "forward", "left", "right"]
    assert [[int(v) for v in r[1:]] for r in rows[1:]] == confusion.tolist()
    for png in ("confusion.png", "learning_curves.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(report["history"]["loss"]) == 25 and len(report["history"]["val_loss"]) == 25
    assert report["onnx_parity"]["max_abs_diff"] <= 1e-5
    # Macro-F1 recomputed from the confusion matrix: F1 = 2 tp / (2 tp + fp + fn) per class.
    tp = np.diag(confusion)
    fp, fn = confusion.sum(axis=0) - tp, confusion.sum(axis=1) - tp
    assert test["macro_f1"] == pytest.approx(np.mean(2 * tp / (2 * tp + fp + fn)))
    # The summary shows the model beside the majority-class baseline. Always answering the
    # majority class m: precision p = share of m in the test split, recall 1, so F1(m) =
    # 2p / (1 + p), and the other classes score 0.
    counts = np.bincount(ds.y[ds.train], minlength=3)
    majority = ["forward", "left", "right"][int(counts.argmax())]
    base_acc = (ds.y[ds.test] == counts.argmax()).mean()
    assert report["baseline"] == pytest.approx(
        {"class": majority, "accuracy": base_acc, "macro_f1": 2 * base_acc / (1 + base_acc) / 3}
    )
    assert f"baseline: always {majority}" in stdout
    assert f"{base_acc:.4f}" in stdout and f"{test['accuracy']:.4f}" in stdout
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left


def test_same_seed_same_metrics_and_explicit_train_command(
    make_dataset: MakeDataset,
    tmp_path: Path,
    tiny_args: list[str],
    capsys: pytest.CaptureFixture[str],
) -> None:
    folder = make_dataset(fmt="parquet", n=160)
    reports = []
    for name, seed, cmd in (("a", "5", []), ("b", "5", ["train"]), ("c", "6", [])):
        out = tmp_path / name
        argv = [*cmd, str(folder / "dataset.parquet"), "-o", str(out), "--seed", seed, *tiny_args]
        code, _, err = run(argv, capsys)
        assert code == 0, err
        reports.append(json.loads((out / "report.json").read_text()))
    a, b, c = reports
    assert a["metrics"] == b["metrics"] and a["history"] == b["history"]
    assert a["history"] != c["history"]


def test_parity_failure_fails_loudly_and_leaves_no_model(
    dataset_dir: Path,
    tmp_path: Path,
    tiny_args: list[str],
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    real = train_module.torch_probabilities

    def off_by_a_bit(*args, **kwargs):  # type: ignore[no-untyped-def]
        return real(*args, **kwargs) + 1e-3

    monkeypatch.setattr(train_module, "torch_probabilities", off_by_a_bit)
    out = tmp_path / "model"
    code, _, err = run([str(dataset_dir), "-o", str(out), *tiny_args], capsys)
    assert code == 2
    assert "ONNX parity check failed" in err and len(err.strip().splitlines()) == 1
    assert "Traceback" not in err
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left


def test_retraining_into_an_existing_model_dir_replaces_the_model(
    dataset_dir: Path, tmp_path: Path, tiny_args: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "model"
    assert run([str(dataset_dir), "-o", str(out), *tiny_args], capsys)[0] == 0
    first = check_artifact(out)[0].onnx_sha256
    assert run([str(dataset_dir), "-o", str(out), "--seed", "1", *tiny_args], capsys)[0] == 0
    assert check_artifact(out)[0].onnx_sha256 != first
    # the model directory and its files get the usual permissions (the umask), not 0700
    import os
    import stat

    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~umask
    assert stat.S_IMODE((out / "model.onnx").stat().st_mode) == 0o666 & ~umask


@pytest.mark.parametrize(
    ("setup", "message"),
    [
        ("missing", "no such dataset"),
        ("garbled", "cannot be read as a dataset table"),
        ("one_class", "one class only"),
        ("nan", "NaN"),
    ],
)
def test_bad_datasets_exit_2_with_one_line(
    make_dataset: MakeDataset,
    tmp_path: Path,
    tiny_args: list[str],
    capsys: pytest.CaptureFixture[str],
    setup: str,
    message: str,
) -> None:
    folder = make_dataset(classes=("forward",) if setup == "one_class" else ("forward", "left"))
    table = folder / "dataset.csv"
    if setup == "missing":
        folder = tmp_path / "absent"
    elif setup == "garbled":
        table.write_bytes(b'"unterminated\n\x00\x01\x02')
    elif setup == "nan":
        lines = table.read_text().splitlines()
        cells = lines[3].split(",")
        cells[5] = "nan"
        lines[3] = ",".join(cells)
        table.write_text("\n".join(lines) + "\n")
    out = tmp_path / "model"
    for cmd in ([], ["cv"]):
        code, stdout, err = run([*cmd, str(folder), "-o", str(out), *tiny_args], capsys)
        assert code == 2
        assert message in err and len(err.strip().splitlines()) == 1, err
        assert "Traceback" not in err and stdout == ""
        assert not out.exists()


def test_debug_shows_the_traceback(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run([str(tmp_path / "absent"), "-o", str(tmp_path / "m"), "--debug"], capsys)
    assert code == 2 and "Traceback" in err and "no such dataset" in err


def test_cv_reports_each_fold_and_mean_std(
    dataset_dir: Path, tmp_path: Path, tiny_args: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cv"
    code, stdout, err = run(
        ["cv", str(dataset_dir), "--folds", "3", "-o", str(out), *tiny_args], capsys
    )
    assert code == 0, err
    result = json.loads((out / "cv.json").read_text())
    accs = [f["accuracy"] for f in result["per_fold"]]
    assert len(accs) == 3 and min(accs) > 0.6
    assert result["summary"]["accuracy"]["mean"] == pytest.approx(np.mean(accs))
    assert result["summary"]["accuracy"]["std"] == pytest.approx(np.std(accs))
    assert f"{np.mean(accs):.4f} ± {np.std(accs):.4f}" in stdout
    assert (out / "cv_folds.csv").read_text().splitlines()[0].startswith("fold,accuracy,macro_f1")
    grouped = tmp_path / "cvg"
    argv = ["cv", str(dataset_dir), "--folds", "3", "--groups", "blocks", "-o", str(grouped)]
    assert run([*argv, *tiny_args], capsys)[0] == 0
    assert json.loads((grouped / "cv.json").read_text())["groups"] == "blocks"


def test_cv_with_fewer_samples_of_a_class_than_folds(
    make_dataset: MakeDataset, tiny_args: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    folder = make_dataset(n=60)  # about 15 training rows per class
    ds = load_dataset(folder)
    fewest = min(ds.class_counts(ds.train).values())
    folds = fewest + 1
    code, _, err = run(["cv", str(folder), "--folds", str(folds), *tiny_args], capsys)
    assert code == 2
    assert f"has {fewest} sample(s) in the train split, fewer than the {folds} folds" in err
    assert f"use --folds {fewest} or fewer" in err


def test_grid_from_yaml_writes_the_table_and_exports_the_best(
    dataset_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = tmp_path / "grid.yaml"
    grid.write_text("optimizer: [adam, sgd]\nbatch_size: [16, 64]\nepochs: 8\n")
    out, model = tmp_path / "grid", tmp_path / "best"
    argv = ["grid", str(dataset_dir), "--grid", str(grid), "--hidden", "16", "--folds", "2"]
    code, _, err = run([*argv, "-o", str(out), "--export", str(model), "--quiet"], capsys)
    assert code == 0, err
    with open(out / "grid_results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4
    assert {"optimizer", "batch_size", "epochs", "mean_accuracy", "std_accuracy"} <= set(rows[0])
    assert {"mean_loss", "std_loss", "rank"} <= set(rows[0])
    assert all(float(r["mean_loss"]) > 0 for r in rows)
    best_row = next(r for r in rows if r["rank"] == "1")
    summary = json.loads((out / "best_params.json").read_text())
    best = summary["best_params"]
    assert (best["optimizer"], str(best["batch_size"])) == (
        best_row["optimizer"],
        best_row["batch_size"],
    )
    assert best["mean_accuracy"] == pytest.approx(float(best_row["mean_accuracy"]))
    meta = check_artifact(model)[0]
    assert meta.training["optimizer"] == best["optimizer"]
    assert meta.training["batch_size"] == best["batch_size"] and meta.training["epochs"] == 8


def test_grid_from_json_with_halving_search(
    dataset_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = tmp_path / "grid.json"
    grid.write_text(json.dumps({"init": ["glorot_uniform", "uniform", "normal"], "epochs": [9]}))
    out = tmp_path / "halving"
    argv = ["grid", str(dataset_dir), "--grid", str(grid), "--search", "halving", "--folds", "2"]
    code, _, err = run(
        [*argv, "--resource", "epochs", "--hidden", "8", "-o", str(out), "--quiet"], capsys
    )
    assert code == 0, err
    with open(out / "grid_results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    iterations = sorted({int(r["iteration"]) for r in rows})
    assert iterations == [0, 1]
    assert {int(r["n_resources"]) for r in rows if r["iteration"] == "1"} == {9}
    assert len([r for r in rows if r["iteration"] == "0"]) == 3


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("learning_rat: [0.1]\n", "unknown grid key 'learning_rat'"),
        ("optimizer: [adam, adagrad]\n", "grid value 'adagrad' for 'optimizer' is not valid"),
        ("epochs: [10, -1]\n", "grid value -1 for 'epochs'"),
        ("init: [: oops\n", "not valid YAML"),
    ],
)
def test_bad_grid_files_exit_2(
    dataset_dir: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    text: str,
    message: str,
) -> None:
    grid = tmp_path / "grid.yaml"
    grid.write_text(text)
    out = tmp_path / "out"
    code, _, err = run(["grid", str(dataset_dir), "--grid", str(grid), "-o", str(out)], capsys)
    assert code == 2
    assert message in err and str(grid) in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_usage_errors_exit_2(dataset_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run([str(dataset_dir)], capsys)  # no -o
    assert code == 2 and "-o/--out" in err
    code, _, err = run(["grid", str(dataset_dir), "-o", "x", "--search", "random"], capsys)
    assert code == 2 and "invalid choice" in err


def test_progress_bars_on_stderr_unless_quiet(
    dataset_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tiny = ["--hidden", "8", "--epochs", "3"]
    code, stdout, err = run(["cv", str(dataset_dir), "--folds", "2", *tiny], capsys)
    assert code == 0 and "folds: 100%" in err and "2/2" in err
    assert "folds" not in stdout
    grid = tmp_path / "g.json"
    grid.write_text(json.dumps({"batch_size": [16, 32]}))
    argv = [
        "grid",
        str(dataset_dir),
        "--grid",
        str(grid),
        "--folds",
        "2",
        "-o",
        str(tmp_path / "g"),
    ]
    code, _, err = run([*argv, *tiny], capsys)
    assert code == 0 and "grid fits: 100%" in err and "4/4" in err
    code, _, err = run([str(dataset_dir), "-o", str(tmp_path / "m"), *tiny], capsys)
    assert code == 0 and "epochs" in err
