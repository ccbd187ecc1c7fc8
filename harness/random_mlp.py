"""An adaptable MLP with random weights, exported as ``aisra-train`` does (needs PyTorch).

For tests of on-line adaptation (:mod:`aisra.adaptive_policy`), which need a graph with the
last hidden layer as a ``features`` output; the committed ``tests/fixtures/sector_model`` has
none (:mod:`harness.sector_model`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from aisra.labels import CLASS_NAMES
from harness.synthetic import labeled_scans


def random_scans(n: int, seed: int) -> npt.NDArray[np.float32]:
    """``n`` synthetic 360-beam scenes of the nine classes, with distractors."""
    x, _ = labeled_scans(n, 360, CLASS_NAMES, seed=seed, distractors=0.3)
    return x.astype(np.float32)


def export_random_mlp(out: Path, hidden: tuple[int, ...], seed: int) -> Path:
    """An MLP 360 → ``hidden`` → 9 of PyTorch's initial weights plus noise (``seed``), exported
    to ``out`` with the min-max scaler of :func:`harness.sector_model.scaler_dict`."""
    import torch

    from harness.sector_model import scaler_dict
    from training.export import export_artifact
    from training.nets import MLP

    torch.manual_seed(seed)
    mlp = MLP(360, hidden, len(CLASS_NAMES))
    with torch.no_grad():
        for p in mlp.parameters():
            p.add_(0.05 * torch.randn_like(p))
    export_artifact(
        mlp,
        out,
        classes=list(CLASS_NAMES),
        beams=360,
        scaler=scaler_dict(),
        train_rows=random_scans(64, seed=5),
    )
    return out


__all__ = ["export_random_mlp", "random_scans"]
