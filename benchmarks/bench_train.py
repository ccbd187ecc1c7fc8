"""Training benchmark at the source study's scale: our loop vs a DataLoader, a roofline, halving.

    python benchmarks/bench_train.py                       # 245,000 x 360, 3 classes, batch 64
    python benchmarks/bench_train.py --rows 20000 --grid-epoch-scale 0.02   # a quick look

Reports, in one run:
1. samples/s of one epoch of ``training.estimator.train_epoch`` (in-memory tensors, batches as
   slices of a shuffled copy, fused Adam);
2. samples/s of the same epoch through ``DataLoader(TensorDataset(...), shuffle=True)`` with the
   textbook loop, and the ratio of the two (goal: at least 1.5x);
3. the achieved training FLOP/s (2 FLOPs per weight per sample forward, 2 for the weight
   gradients, 2 for the input gradients of every layer but the first, which the loop skips)
   against this machine's large-matmul FLOP/s with the same threads, as a roofline;
4. on ``--grid-fraction`` of the rows, the wall time of the study's default grid through
   ``GridSearchCV`` and through successive halving (``HalvingGridSearchCV``), and whether both
   pick the same best candidate. The study's epochs (100, 150, 200) take hours here even on a tenth
   of the data; ``--grid-epoch-scale`` multiplies them (the figures say which were used).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
import time
from typing import Any

import joblib
import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader, TensorDataset

from harness.synthetic import labeled_scans
from training.estimator import make_optimizer, torch_threads, train_epoch
from training.grid import STUDY_GRID, best_params, fit_search, make_search
from training.nets import MLP
from training.parallel import fit_backend

STUDY_ROWS = 245_000
CLASSES = ("forward", "left", "right")


def training_flops_per_sample(sizes: list[int]) -> int:
    """Matmul FLOPs of one sample's training step in ``training.loop``: 2 per multiply-add.

    Forward and weight gradients are one multiply-add per weight each; input gradients too, but
    not for the first layer (nothing needs the gradient of the scans), so 6W - 2W_first.
    """
    weights = [a * b for a, b in itertools.pairwise(sizes)]
    return 6 * sum(weights) - 2 * weights[0]


class Clock:
    """Wall and process CPU time of a block: on a shared machine the CPU time of a one-thread
    loop is the figure that other people's work does not inflate."""

    def __enter__(self) -> Clock:
        self.wall0, self.cpu0 = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall = time.perf_counter() - self.wall0
        self.cpu = time.process_time() - self.cpu0


def epoch_ours(x: torch.Tensor, y: torch.Tensor, sizes: list[int], batch: int) -> Clock:
    model = MLP(sizes[0], sizes[1:-1], sizes[-1])
    opt = make_optimizer("adam", model.parameters(), 1e-3)
    g = torch.Generator().manual_seed(0)
    with Clock() as clock:
        train_epoch(model, opt, x, y, batch, g)
    return clock


def epoch_dataloader(x: torch.Tensor, y: torch.Tensor, sizes: list[int], batch: int) -> Clock:
    """The textbook loop: DataLoader over a TensorDataset, autograd, Adam with its defaults."""
    model = MLP(sizes[0], sizes[1:-1], sizes[-1])
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    loader = DataLoader(TensorDataset(x, y), batch_size=batch, shuffle=True)
    with Clock() as clock:
        model.train()
        for xb, yb in loader:
            loss = F.cross_entropy(model(xb), yb)
            opt.zero_grad()
            loss.backward()
            opt.step()
    return clock


def matmul_flops(n: int = 2048, repeat: int = 5) -> float:
    a = torch.rand(n, n)
    b = torch.rand(n, n)
    a @ b  # warm-up
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - t0)
    return 2.0 * n**3 / best


def loop_figures(args: argparse.Namespace) -> dict[str, Any]:
    sizes = [args.beams, *args.hidden, len(CLASSES)]
    xs, labels = labeled_scans(args.rows, args.beams, CLASSES, seed=0)
    x = torch.from_numpy(xs)
    y = torch.from_numpy(np.searchsorted(np.asarray(CLASSES), labels).astype(np.int64))
    flops = training_flops_per_sample(sizes)
    out: dict[str, Any] = {
        "rows": args.rows,
        "layers": sizes,
        "batch": args.batch,
        "flops_per_sample": flops,
        "threads": {},
    }
    for threads in args.threads:
        with torch_threads(threads):
            epoch_ours(x[:4096], y[:4096], sizes, args.batch)  # warm-up
            # Alternate the two loops so that both see the same share of a busy machine; keep
            # the best epoch of each (the least disturbed).
            ours: list[Clock] = []
            loader: list[Clock] = []
            for _ in range(args.repeat):
                ours.append(epoch_ours(x, y, sizes, args.batch))
                loader.append(epoch_dataloader(x, y, sizes, args.batch))
            peak = matmul_flops()
        n = x.shape[0]
        fig = {
            "ours_samples_per_s": n / min(c.wall for c in ours),
            "dataloader_samples_per_s": n / min(c.wall for c in loader),
            "ours_samples_per_cpu_s": n / min(c.cpu for c in ours),
            "dataloader_samples_per_cpu_s": n / min(c.cpu for c in loader),
            "matmul_flops": peak,
        }
        fig["ratio"] = fig["ours_samples_per_s"] / fig["dataloader_samples_per_s"]
        fig["ratio_cpu"] = fig["ours_samples_per_cpu_s"] / fig["dataloader_samples_per_cpu_s"]
        fig["achieved_flops"] = fig["ours_samples_per_s"] * flops
        fig["roofline_fraction"] = fig["achieved_flops"] / peak
        out["threads"][threads] = fig
        print(
            f"threads {threads}: our loop {fig['ours_samples_per_s']:,.0f} samples/s, DataLoader "
            f"{fig['dataloader_samples_per_s']:,.0f} samples/s, ratio {fig['ratio']:.2f}x "
            f"(per CPU second: {fig['ours_samples_per_cpu_s']:,.0f} vs "
            f"{fig['dataloader_samples_per_cpu_s']:,.0f}, {fig['ratio_cpu']:.2f}x); "
            f"{fig['achieved_flops'] / 1e9:.1f} GFLOP/s of {peak / 1e9:.1f} GFLOP/s "
            f"large-matmul ({100 * fig['roofline_fraction']:.0f}%)",
            flush=True,
        )
    return out


def grid_figures(args: argparse.Namespace) -> dict[str, Any]:
    n = max(300, round(args.rows * args.grid_fraction))
    xs, labels = labeled_scans(n, args.beams, CLASSES, seed=1, label_noise=0.1)
    grid = {k: list(v) for k, v in STUDY_GRID.items()}
    grid["epochs"] = sorted({max(1, round(e * args.grid_epoch_scale)) for e in grid["epochs"]})
    base = {"hidden": list(args.hidden), "n_threads": 1, "seed": 0}
    out: dict[str, Any] = {"rows": n, "folds": args.grid_folds, "grid": grid, "jobs": args.jobs}
    picks = {}
    with fit_backend(args.jobs):  # start the worker processes before timing anything
        joblib.Parallel()(joblib.delayed(torch.get_num_threads)() for _ in range(args.jobs))
    for search in ("halving", "exhaustive"):
        searcher = make_search(grid, base, args.grid_folds, seed=0, search=search)
        t0 = time.perf_counter()
        with fit_backend(args.jobs):
            fit_search(searcher, xs, labels)
        wall = time.perf_counter() - t0
        best = best_params(searcher)
        picks[search] = {k: v for k, v in best.items() if k != "mean_accuracy"}
        fits = len(searcher.cv_results_["params"]) * args.grid_folds
        out[search] = {"wall_s": wall, "fits": fits, "best": best}
        print(
            f"grid on {n:,} rows, {args.grid_folds} folds, epochs {grid['epochs']}, "
            f"{args.jobs} job(s): {search} {wall:,.0f} s for {fits} fits, best {json.dumps(best)}",
            flush=True,
        )
        if search == "exhaustive":
            exhaustive = searcher
    r = exhaustive.cv_results_
    halving_pick = {f"mlp__{k}": v for k, v in picks["halving"].items()}
    i = next(i for i, p in enumerate(r["params"]) if p == halving_pick)
    rank = int(r["rank_test_accuracy"][i])
    out["halving_pick_exhaustive_accuracy"] = float(r["mean_test_accuracy"][i])
    out["same_best"] = picks["halving"] == picks["exhaustive"]
    out["halving_pick_rank_in_exhaustive"] = rank
    out["speedup"] = out["exhaustive"]["wall_s"] / out["halving"]["wall_s"]
    print(
        f"halving is {out['speedup']:.1f}x faster; same best candidate: {out['same_best']} "
        f"(halving's pick ranks {rank} of {len(r['params'])} in the exhaustive search, "
        f"accuracy {r['mean_test_accuracy'][i]:.4f} there; ranks are shared by ties)"
    )
    return out


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--rows", type=int, default=STUDY_ROWS, help="rows (245,000)")
    p.add_argument("--beams", type=int, default=360)
    p.add_argument("--hidden", type=lambda s: [int(v) for v in s.split(",")], default=[184, 184])
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--threads", type=lambda s: [int(v) for v in s.split(",")], default=[1, 2])
    p.add_argument("--repeat", type=int, default=3, help="epochs timed per loop; best kept (3)")
    p.add_argument("--grid-fraction", type=float, default=0.1, help="share of rows for the grid")
    p.add_argument("--grid-epoch-scale", type=float, default=1.0, help="multiplies 100,150,200")
    p.add_argument("--grid-folds", type=int, default=3)
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel grid fits")
    p.add_argument("--skip-grid", action="store_true")
    p.add_argument("--json", default=None, help="also write the figures to this JSON file")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"torch {torch.__version__}, {os.cpu_count()} CPU(s), load average {load:.1f}", flush=True
    )
    figures: dict[str, Any] = {"load_average_at_start": load, "loop": loop_figures(args)}
    if not args.skip_grid:
        figures["grid"] = grid_figures(args)
    if args.json:
        from aisra.atomic import write_json

        write_json(args.json, figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
