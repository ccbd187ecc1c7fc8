"""``aisra-train rehearsal``: build a model's rehearsal buffer (:mod:`aisra.rehearsal`) from the
train split of its dataset: a class-stratified sample of the scans, in the readout's feature
space (an ESN's states are stepped through each recording in time order)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aisra.adaptive_policy import AdaptivePolicy, not_adaptable
from aisra.artifact import read_meta
from aisra.errors import AisraError
from aisra.rehearsal import DEFAULT_SIZE, sample_rows, write_rehearsal
from training.dataset import Dataset


def build_rehearsal(
    model_dir: Path | str, ds: Dataset, size: int = DEFAULT_SIZE, seed: int = 0
) -> tuple[Path, int]:
    """Write ``rehearsal.npz`` beside the model; its path and the number of scans."""
    meta = read_meta(model_dir)
    reason = not_adaptable(meta)
    if reason is not None:
        raise AisraError(f"no rehearsal buffer for a model that cannot adapt: {reason}", model_dir)
    if ds.beams != meta.beams:
        raise AisraError(f"has {ds.beams} beams, the model {meta.beams}", ds.path)
    missing = sorted(set(ds.classes) - set(meta.classes))
    if missing:
        raise AisraError(f"has classes the model lacks: {', '.join(missing)}", ds.path)
    to_model = np.array([meta.classes.index(c) for c in ds.classes], dtype=np.int64)
    train = np.flatnonzero(ds.train)
    if train.size == 0:
        raise AisraError("has no train rows", ds.path)
    picked = train[sample_rows(ds.y[train], size, seed)]
    policy = AdaptivePolicy(model_dir, intra_op_threads=1)
    if policy.state is None:
        features = policy.features_of(ds.x[picked])
    else:  # the state at a scan depends on the scans before it in its recording
        rec = ds.recordings if ds.recordings is not None else np.zeros(len(ds.y), np.int64)
        stamps = ds.stamps_ns if ds.stamps_ns is not None else np.arange(len(ds.y))
        features = np.empty((len(picked), policy.rls.inputs - 1))
        for r in np.unique(rec[picked]):
            rows = np.flatnonzero(rec == r)
            rows = rows[np.argsort(stamps[rows], kind="stable")]
            states = policy.features_of(ds.x[rows])
            where = {int(j): i for i, j in enumerate(rows)}
            for k, j in enumerate(picked):
                if rec[j] == r:
                    features[k] = states[where[int(j)]]
    ok = np.isfinite(features).all(axis=1)
    path = write_rehearsal(model_dir, features[ok], to_model[ds.y[picked][ok]])
    return path, int(ok.sum())


__all__ = ["build_rehearsal"]
