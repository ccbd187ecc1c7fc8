"""The Dask path: a grid on a real LocalCluster with two worker processes equals the local run."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from training.cli import main

pytest.importorskip("distributed")


def read_table(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k != "mean_fit_seconds"} for r in csv.DictReader(f)]


def test_grid_on_a_local_cluster_equals_the_local_run(
    make_dataset, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:  # type: ignore[no-untyped-def]
    folder = make_dataset(n=160)
    grid = tmp_path / "grid.yaml"
    grid.write_text("optimizer: [adam, rmsprop]\ninit: [glorot_uniform, normal]\n")
    common = ["grid", str(folder), "--grid", str(grid), "--hidden", "8", "--epochs", "4"]
    common += ["--batch-size", "16", "--folds", "2", "--seed", "11", "--quiet"]
    assert main([*common, "-o", str(tmp_path / "local"), "--jobs", "1"]) == 0
    assert main([*common, "-o", str(tmp_path / "dask"), "--scheduler", "local", "--jobs", "2"]) == 0
    out = capsys.readouterr().out
    local = read_table(tmp_path / "local" / "grid_results.csv")
    dask = read_table(tmp_path / "dask" / "grid_results.csv")
    assert len(local) == 4
    assert dask == local  # same candidates, same scores to the last digit
    assert len({r["mean_accuracy"] for r in local}) > 1  # the candidates do differ
    assert '"ran_on": "dask at tcp://' in (tmp_path / "dask" / "best_params.json").read_text()
    assert "best:" in out
