"""Offline: how a model's test-split predictions change under the invalid returns of a real laser.

Each test scan of a dataset (in time order per recording) gets a real mask from a mask library
(``aisra-extract masks``; runs of consecutive real scans, :meth:`MaskLibrary.draw`) laid over it:
a lost return takes the dataset's invalid value, as preprocessing gives one. Reported per model
(MLP model directories, onnxruntime): accuracy clean and masked, the share of predictions that
changed, and, among the scans with something nearer than 0.5 m within ±30° ahead (on the clean
scan), the share predicted ``forward`` clean and masked (issue 17's figures).

    python -m studies.masked_accuracy DATASET --masks LIB.npz --model DIR [--model DIR…]
        [--seeds 0,1,2] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

NEAR_M = 0.5
AHEAD_DEG = 30.0


def near_ahead(x: npt.NDArray[Any], near: float = NEAR_M, half_deg: float = AHEAD_DEG) -> Any:
    """Rows with a return nearer than ``near`` within ±``half_deg`` of straight ahead (beam ``i``
    at ``i·360/beams``°; returns at or below 0 are not returns)."""
    beams = x.shape[1]
    deg = np.arange(beams) * 360.0 / beams
    ahead = (deg <= half_deg) | (deg >= 360.0 - half_deg)
    r = x[:, ahead]
    return ((r > 0) & (r < near)).any(axis=1)


def masked_figures(
    predict: Any,
    x: npt.NDArray[Any],
    y: npt.NDArray[Any],
    masks: npt.NDArray[np.bool_],
    fill: float,
    forward: int,
) -> dict[str, float]:
    """The figures of one model (``predict``: rows → class codes) for one set of masks."""
    clean = np.asarray(predict(x))
    masked_x = np.where(masks, fill, x).astype(x.dtype)
    masked = np.asarray(predict(masked_x))
    near = near_ahead(x)
    return {
        "accuracy_clean": float((clean == y).mean()),
        "accuracy_masked": float((masked == y).mean()),
        "changed": float((clean != masked).mean()),
        "near_ahead_rows": int(near.sum()),
        "near_forward_clean": float((clean[near] == forward).mean()) if near.any() else 0.0,
        "near_forward_masked": float((masked[near] == forward).mean()) if near.any() else 0.0,
        "invalid_share": float(masks.mean()),
    }


def main(argv: list[str] | None = None) -> int:
    from aisra.policy import OnnxPolicy
    from data_tools.mask_library import load_library
    from training.augment_dropout import invalid_fill
    from training.dataset import load_dataset
    from training.temporal import sequence_rows

    p = argparse.ArgumentParser(
        prog="python -m studies.masked_accuracy", description=__doc__.splitlines()[0]
    )
    p.add_argument("dataset", type=Path)
    p.add_argument("--masks", type=Path, required=True)
    p.add_argument("--model", type=Path, action="append", required=True)
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    ds = load_dataset(args.dataset)
    lib = load_library(args.masks)
    rows = sequence_rows(ds, ds.test)
    x, y = ds.x[rows], ds.y[rows]
    fill = invalid_fill(ds.invalid_value, ds.report, ds.x)
    forward = ds.classes.index("forward")
    seeds = [int(s) for s in args.seeds.split(",")]
    masks = {s: lib.draw(len(x), ds.beams, seed=s) for s in seeds}
    out: dict[str, Any] = {"dataset": str(args.dataset), "masks": str(args.masks), "rows": len(x)}
    for model in args.model:
        policy = OnnxPolicy(model)
        classes = [ds.classes.index(c) for c in policy.classes]

        def predict(rows: npt.NDArray[Any], p: Any = policy, c: list[int] = classes) -> Any:
            return np.asarray(c)[p.predict_proba(rows.astype(np.float32)).argmax(axis=1)]

        per = {s: masked_figures(predict, x, y, masks[s], fill, forward) for s in seeds}
        out[str(model)] = per
        keys = list(next(iter(per.values())))
        vals = {k: [v[k] for v in per.values()] for k in keys}
        lo_hi = {k: (min(v), max(v)) for k, v in vals.items()}
        print(
            f"{model}: accuracy {lo_hi['accuracy_clean'][0]:.3f} clean, "
            f"{lo_hi['accuracy_masked'][0]:.3f}–{lo_hi['accuracy_masked'][1]:.3f} masked; "
            f"changed {lo_hi['changed'][0]:.3f}–{lo_hi['changed'][1]:.3f}; forward near ahead "
            f"{lo_hi['near_forward_clean'][0]:.2f} clean, "
            f"{lo_hi['near_forward_masked'][0]:.2f}–{lo_hi['near_forward_masked'][1]:.2f} masked "
            f"({lo_hi['near_ahead_rows'][0]} scans; seeds {args.seeds})"
        )
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
