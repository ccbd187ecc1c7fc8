"""``benchmarks/bench_train.py`` runs at a reduced size and prints consistent figures."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks import bench_train


def test_reduced_benchmark_prints_and_writes_its_figures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "bench.json"
    argv = ["--rows", "1500", "--beams", "24", "--hidden", "16", "--threads", "1", "--repeat", "1"]
    argv += ["--grid-fraction", "0.4", "--grid-epoch-scale", "0.01", "--grid-folds", "2"]
    assert bench_train.main([*argv, "--jobs", "1", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    figures = json.loads(out.read_text())
    loop = figures["loop"]["threads"]["1"]
    assert loop["ratio"] == pytest.approx(
        loop["ours_samples_per_s"] / loop["dataloader_samples_per_s"]
    )
    assert figures["loop"]["flops_per_sample"] == 6 * (24 * 16 + 16 * 3)
    assert (
        0
        < loop["roofline_fraction"]
        == pytest.approx(loop["achieved_flops"] / loop["matmul_flops"])
    )
    grid = figures["grid"]
    assert grid["rows"] == 600 and grid["grid"]["epochs"] == [1, 2]
    assert grid["exhaustive"]["fits"] == 36 * 2  # 2 x 3 x 2 x 3 candidates, 2 folds
    assert grid["halving"]["fits"] > 0 and grid["speedup"] > 0
    assert f"ratio {loop['ratio']:.2f}x" in printed
    assert "same best candidate:" in printed
