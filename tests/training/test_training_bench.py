"""``benchmarks/bench_train.py``: its FLOP count against a hand-worked net and torch's own
counter, and a reduced run whose figures rest on that count."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from torch.utils.flop_counter import FlopCounterMode

from benchmarks import bench_train
from training.estimator import make_optimizer
from training.loop import train_epoch
from training.nets import MLP

# A 24-16-3 net, by hand (2 FLOPs per multiply-add, per sample):
#   forward:          2 * (24*16 + 16*3)   = 864
#   weight gradients: 2 * (24*16 + 16*3)   = 864
#   input gradients:  2 * (16*3), layer 2 only (the scans need no gradient) = 96
HAND_FLOPS_24_16_3 = 864 + 864 + 96


def test_flops_per_sample_of_a_hand_worked_net() -> None:
    assert bench_train.training_flops_per_sample([24, 16, 3]) == HAND_FLOPS_24_16_3 == 1824


def test_flops_per_sample_match_what_torch_counts_in_the_loop() -> None:
    """torch's FlopCounterMode, over one real epoch of ``train_epoch``, agrees per sample."""
    sizes, batch, batches = [20, 12, 8, 4], 32, 3
    model = MLP(sizes[0], sizes[1:-1], sizes[-1])
    opt = make_optimizer("adam", model.parameters(), 1e-3)
    x = torch.rand(batch * batches, sizes[0])
    y = torch.randint(0, sizes[-1], (batch * batches,))
    with FlopCounterMode(display=False) as counter:
        train_epoch(model, opt, x, y, batch, torch.Generator().manual_seed(0))
    per_sample = counter.get_total_flops() / len(x)
    assert bench_train.training_flops_per_sample(sizes) == per_sample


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
    assert figures["loop"]["flops_per_sample"] == HAND_FLOPS_24_16_3
    assert loop["achieved_flops"] == pytest.approx(loop["ours_samples_per_s"] * 1824)
    # A 24-16-3 net at batch 64 cannot come near a 2048² matmul's FLOP/s.
    assert 0 < loop["roofline_fraction"] < 1
    grid = figures["grid"]
    assert grid["rows"] == 600 and grid["grid"]["epochs"] == [1, 2]
    assert grid["exhaustive"]["fits"] == 36 * 2  # 2 x 3 x 2 x 3 candidates, 2 folds
    assert grid["halving"]["fits"] > 0 and grid["speedup"] > 0
    assert f"ratio {loop['ratio']:.2f}x" in printed
    assert "same best candidate:" in printed
