"""Time order: segments and resets, decision points, the persistence baseline, mirroring, the
history window; and the whole of aisra-train with --model history|esn on a dataset where memory
matters (sequences rebuilt from bag + stamp, block splits, step export with parity)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aisra.policy import OnnxPolicy
from aisra.scan import RANGE_MAX
from data_tools.dataset_format import table_part, write_dataset
from data_tools.scaler import fit_scaler
from harness.memory_task import memory_episodes
from harness.synthetic import labeled_scans
from training.cli import main
from training.history import history_features, history_windows
from training.models import model_pipeline
from training.temporal import (
    decision_masks,
    mirror_beams,
    mirror_rows,
    segment_starts,
    sequence_metrics,
    with_meta,
)

BEAMS = 36


def test_segments_start_at_a_new_bag_a_gap_or_time_going_back() -> None:
    rec = np.array([0, 0, 0, 0, 1, 1, 1, 1], dtype=float)
    t = np.array([0.0, 0.1, 0.4, 2.0, 0.0, 0.1, 0.05, 0.15])
    starts = segment_starts(rec, t, reset_gap=1.0)
    # 0.1→0.4 is a dropped scan (same segment); 0.4→2.0 a gap; bag 1; 0.1→0.05 goes back.
    assert starts.tolist() == [True, False, False, True, True, False, True, False]


def test_decision_points_and_persistence() -> None:
    y = np.array([0, 0, 0, 1, 1, 1, 1, 1, 2, 2])
    starts = np.zeros(10, dtype=bool)
    starts[0] = True
    has_prev, change, near = decision_masks(y, starts)
    assert np.flatnonzero(change).tolist() == [3, 8]
    assert np.flatnonzero(near).tolist() == [1, 2, 3, 4, 5, 6, 7, 8, 9]
    assert not has_prev[0] and has_prev[1:].all()
    m = sequence_metrics(y, y.copy(), starts, np.arange(3))
    assert m["accuracy"] == m["decision_accuracy"] == 1.0
    # persistence: right everywhere but at the two changes, over the 9 rows with a predecessor
    assert m["persistence_accuracy"] == pytest.approx(7 / 9)
    assert m["decision_share"] == pytest.approx(0.2)
    # A segment start hides a change: its row has no predecessor in the segment.
    starts[8] = True
    assert np.flatnonzero(decision_masks(y, starts)[1]).tolist() == [3]


def test_mirror_flips_beams_about_the_forward_axis_and_swaps_classes() -> None:
    idx = mirror_beams(8)  # beam i at i·45°: 45° (left) ↔ 315° (right); 0° and 180° stay
    assert idx.tolist() == [0, 7, 6, 5, 4, 3, 2, 1]
    names = ["forward", "left", "right", "forward_left", "forward_right", "stop"]
    r = np.arange(8, dtype=float)[None, :].repeat(6, 0)
    X = with_meta(r, np.zeros(6), np.arange(6) * 0.1)
    Xm, ym = mirror_rows(X, np.arange(6), names)
    assert len(Xm) == 12
    assert [names[c] for c in ym[6:]] == [
        "forward",
        "right",
        "left",
        "forward_right",
        "forward_left",
        "stop",
    ]
    assert Xm[6, :8].tolist() == [0, 7, 6, 5, 4, 3, 2, 1]
    assert (Xm[6:, -2] != 0).all()  # the mirrored copy is a recording of its own
    # A class whose mirror the model does not have is not mirrored (it would lie).
    _, yo = mirror_rows(X[:2], np.array([0, 1]), ["forward", "left"])
    assert yo.tolist() == [0, 1, 0]


def test_history_window_repeats_the_first_scan_of_each_segment() -> None:
    r = np.arange(5, dtype=float)[:, None] * np.ones((1, 2))
    starts = np.array([True, False, False, True, False])
    w = history_windows(r, starts, 2)
    assert w[:, :, 0].tolist() == [[0, 0], [0, 0], [1, 0], [3, 3], [3, 3]]
    d = history_features(r, w, "diff")
    assert d[2, :2].tolist() == [2, 2] and d[2, 2:].tolist() == [1, 1, 2, 2]


def test_a_mirrored_scene_gives_the_mirrored_class_with_augment_mirror() -> None:
    """Trained on obstacles on the left only (driver turns right), plus a handful of 'left'
    rows so the class exists: with --augment mirror the model turns left at a mirrored scene."""
    classes = ("forward", "left", "right")
    x, labels = labeled_scans(300, BEAMS, ("forward", "right"), seed=0)
    xl, ll = labeled_scans(6, BEAMS, ("left",), seed=1)
    x, labels = np.vstack([x, xl]), np.concatenate([labels, ll])
    code = {c: i for i, c in enumerate(classes)}
    y = np.array([code[c] for c in labels])
    X = with_meta(x, np.arange(len(x)), np.zeros(len(x)))  # every scan its own recording
    params = {"hidden": (32,), "epochs": 40, "seed": 0}
    test = x[labels == "right"][:50]
    mirrored = with_meta(test[:, mirror_beams(BEAMS)], np.arange(50), np.zeros(50))
    plain = model_pipeline("mlp", params, classes).fit(X, y)
    aug = model_pipeline("mlp", params | {"augment": "mirror"}, classes).fit(X, y)
    left = code["left"]
    assert (aug.predict(mirrored) == left).mean() > 0.9
    assert (plain.predict(mirrored) == left).mean() < 0.5


# -- the command line on a dataset with memory ------------------------------------------------


def write_memory_dataset(folder: Path, bags: int = 3, episodes: int = 25) -> Path:
    parts, train_x = [], []
    for b in range(bags):
        x, y, stamps, _ = memory_episodes(episodes, BEAMS, seed=10 + b)
        block = (stamps // 2_400_000_000).astype(np.int64)  # 2.4 s blocks: two episodes each
        is_test = (block % 4) == 3
        parts.append(
            table_part(
                stamp_ns=stamps + b * 10**12,
                bag=f"bag{b}.mcap",
                block=block + 1000 * b,
                ranges=x,
                label=y,
                is_test=is_test,
            )
        )
        train_x.append(x[~is_test])
    folder.mkdir(parents=True, exist_ok=True)
    write_dataset(folder, parts, "csv", fit_scaler(train_x), invalid_value=RANGE_MAX)
    return folder


@pytest.fixture(scope="module")
def memory_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_memory_dataset(tmp_path_factory.mktemp("memory") / "ds")


ESN_ARGS = ["--model", "esn", "--units", "80", "--pool", "12", "--washout", "0", "--ridge", "0.01"]


def test_train_esn_exports_a_step_model_that_passes_parity(
    memory_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "esn"
    assert main(["train", str(memory_dataset), "-o", str(out), *ESN_ARGS, "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "ONNX step parity" in printed and "decision points" in printed
    meta = json.loads((out / "model.json").read_text())
    assert meta["kind"] == "esn"
    assert meta["state"]["shape"] == [1, 80] and meta["state"]["init"] == "zeros"
    assert meta["state"]["reset_gap"] == 1.0
    report = json.loads((out / "report.json").read_text())
    assert report["onnx_parity"]["max_abs_diff"] <= report["onnx_parity"]["tolerance"]
    seq = report["sequence"]["test"]
    assert 0 < seq["decision_share"] < 0.5
    assert report["metrics"]["test"]["accuracy"] > 0.85  # the hold scans need memory
    policy = OnnxPolicy(out)
    assert policy.stateful and policy.state is not None and policy.state.shape == (1, 80)


def test_train_history_and_mlp_report_decision_points(memory_dataset: Path, tmp_path: Path) -> None:
    tiny = ["--hidden", "16", "--epochs", "15", "--batch-size", "32", "--quiet"]
    assert main([str(memory_dataset), "-o", str(tmp_path / "h"), "--model", "history", *tiny]) == 0
    meta = json.loads((tmp_path / "h" / "model.json").read_text())
    assert meta["kind"] == "history"
    assert meta["state"]["shape"] == [1, 2, BEAMS] and meta["state"]["init"] == "repeat_scan"
    assert main([str(memory_dataset), "-o", str(tmp_path / "m"), "--augment", "mirror", *tiny]) == 0
    report = json.loads((tmp_path / "m" / "report.json").read_text())
    assert report["training"]["augment"] == "mirror"
    assert report["training"]["patience"] == 10  # early stopping is the default
    assert "persistence_accuracy" in report["sequence"]["test"]
    assert "kind" in json.loads((tmp_path / "m" / "model.json").read_text())


def test_cv_with_block_groups_reports_decision_points_and_persistence(
    memory_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["cv", str(memory_dataset), *ESN_ARGS, "--folds", "3", "--groups", "blocks"]
    assert main([*args, "-o", str(tmp_path / "cv"), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "persistence baseline" in printed
    result = json.loads((tmp_path / "cv" / "cv.json").read_text())
    s = result["summary"]
    assert result["kind"] == "esn"
    assert s["accuracy"]["mean"] > 0.8
    assert {"decision_accuracy", "near_decision_macro_f1", "persistence_accuracy"} <= set(s)


def test_grid_over_esn_parameters(
    memory_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = tmp_path / "g.json"
    grid.write_text(json.dumps({"ridge": [0.01, 1.0], "leak": [0.3, 1.0]}))
    args = ["grid", str(memory_dataset), "-o", str(tmp_path / "g"), "--grid", str(grid)]
    assert main([*args, *ESN_ARGS, "--folds", "3", "--groups", "blocks", "--quiet"]) == 0
    best = json.loads((tmp_path / "g" / "best_params.json").read_text())["best_params"]
    assert best["leak"] == 0.3
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"units": [10]}))
    code = main(["grid", str(memory_dataset), "-o", str(tmp_path / "b"), "--grid", str(bad)])
    assert code == 2
    assert "units do not apply to --model mlp" in capsys.readouterr().err


def test_scorer_copes_with_a_test_class_the_fold_never_trained_on() -> None:
    from training.temporal import make_scorer

    x, labels = labeled_scans(90, BEAMS, ("forward", "left", "right"), seed=0)
    y = np.array([{"forward": 0, "left": 1, "right": 2}[c] for c in labels])
    X = with_meta(x, np.zeros(90), np.arange(90) * 0.1)
    train = y != 2
    pipe = model_pipeline("esn", {"units": 30, "pool": 12, "washout": 0}).fit(X[train], y[train])
    scores = make_scorer()(pipe, X, y)
    assert np.isfinite(scores["loss"]) and scores["loss"] < 0
    assert scores["accuracy"] <= train.mean() + 1e-9  # class 2 is never predicted
