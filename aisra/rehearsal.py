"""The rehearsal buffer: a small sample of a model's own training scans, in its readout's feature
space, stored with the model (``rehearsal.npz`` beside ``model.onnx``).

:class:`aisra.adaptive_policy.AdaptivePolicy` replays it into the RLS after each correction,
with the exported readout's logits as the targets (so that corrections do not overwrite what the
model learnt), and its acceptance test checks that an update keeps the exported class on it.

The file (numpy ``.npz``, read with ``allow_pickle=False``, written atomically):

- ``features`` float32 ``[n, units]``: the readout's input for each scan (an MLP's last hidden
  layer; an ESN's reservoir state, the scans stepped in their recording's order);
- ``labels`` int64 ``[n]``: the training label of each, indexing ``model.json``'s classes.

:func:`sample_rows` picks the scans (class-stratified, seeded); :func:`write_rehearsal` writes
it; ``aisra-train rehearsal`` builds it for a model from its dataset.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from aisra.atomic import write_bytes
from aisra.errors import ModelError

REHEARSAL_NPZ = "rehearsal.npz"
DEFAULT_SIZE = 256


@dataclass(frozen=True)
class Rehearsal:
    """``features`` ``[n, units]`` (float64) and ``labels`` ``[n]`` of the stored buffer."""

    features: npt.NDArray[np.float64]
    labels: npt.NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.labels.shape[0])


def rehearsal_path(model_dir: Path | str) -> Path:
    return Path(model_dir) / REHEARSAL_NPZ


def read_rehearsal(model_dir: Path | str, units: int, classes: int) -> Rehearsal | None:
    """The model's buffer, None when it has none; :class:`ModelError` naming the file when it
    cannot be used (not an npz, a pickled array, shapes that do not fit the readout)."""
    path = rehearsal_path(model_dir)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            if "features" not in data or "labels" not in data:
                raise ModelError("needs the arrays 'features' and 'labels'", path)
            feats = np.asarray(data["features"], dtype=np.float64)
            labels = np.asarray(data["labels"])
    except ModelError:
        raise
    except (OSError, ValueError) as e:
        raise ModelError(f"cannot be read as a rehearsal buffer: {e}", path) from None
    if feats.ndim != 2 or feats.shape[1] != units or len(feats) == 0:
        raise ModelError(
            f"features {list(feats.shape)} do not fit the readout's {units} features", path
        )
    if labels.shape != (len(feats),) or labels.dtype.kind not in "iu":
        raise ModelError(f"labels must be {len(feats)} integers, got {labels.shape}", path)
    if labels.min() < 0 or labels.max() >= classes:
        raise ModelError(f"labels must index the model's {classes} classes", path)
    if not np.isfinite(feats).all():
        raise ModelError("features are not all finite", path)
    return Rehearsal(feats, labels.astype(np.int64))


def write_rehearsal(model_dir: Path | str, features: npt.ArrayLike, labels: npt.ArrayLike) -> Path:
    """Write the buffer beside the model, atomically."""
    f = np.asarray(features, dtype=np.float32)
    y = np.asarray(labels, dtype=np.int64)
    if f.ndim != 2 or y.shape != (len(f),):
        raise ValueError(f"features [n, units] and labels [n], got {f.shape} and {y.shape}")
    buf = io.BytesIO()
    np.savez(buf, features=f, labels=y)
    path = rehearsal_path(model_dir)
    write_bytes(path, buf.getvalue())
    return path


def sample_rows(
    labels: npt.ArrayLike, size: int = DEFAULT_SIZE, seed: int = 0
) -> npt.NDArray[np.int64]:
    """Indices of ``size`` rows (all when fewer), as equal a share per class as the classes
    allow (a rare class is not crowded out), seeded; sorted (time order kept)."""
    y = np.asarray(labels)
    if size <= 0:
        raise ValueError(f"size must be positive, got {size}")
    if len(y) <= size:
        return np.arange(len(y), dtype=np.int64)
    rng = np.random.default_rng(seed)
    groups = [rng.permutation(np.flatnonzero(y == c)) for c in np.unique(y)]
    picked: list[int] = []
    quota = size
    for i, g in enumerate(sorted(groups, key=len)):  # small classes first, the rest share
        take = min(len(g), quota // (len(groups) - i))
        picked.extend(int(j) for j in g[:take])
        quota -= take
    return np.sort(np.asarray(picked, dtype=np.int64))


__all__ = [
    "DEFAULT_SIZE",
    "REHEARSAL_NPZ",
    "Rehearsal",
    "read_rehearsal",
    "rehearsal_path",
    "sample_rows",
    "write_rehearsal",
]
