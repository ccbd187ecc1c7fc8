"""aisra.adaptive_policy's safeguards on a trained-style MLP: the rehearsal buffer (stored with
the model, primed into the RLS, replayed), acceptance with undo (a block of corrections that
changes the rehearsal scans' classes is undone exactly), revert and save with the buffer; and
aisra.rehearsal's file checks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from aisra.adaptive_policy import AdaptivePolicy
from aisra.errors import ModelError
from aisra.rehearsal import (
    REHEARSAL_NPZ,
    read_rehearsal,
    rehearsal_path,
    sample_rows,
    write_rehearsal,
)

pytest.importorskip("torch")

from harness.random_mlp import export_random_mlp
from harness.random_mlp import random_scans as scans


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A random 2-hidden-layer MLP exported as aisra-train does, with a rehearsal buffer of 120
    scans labelled with its own classes."""
    out = export_random_mlp(tmp_path_factory.mktemp("mlp") / "model", (32, 24), seed=1)
    plain = AdaptivePolicy(out)
    rows = scans(120, 11)
    write_rehearsal(out, plain.features_of(rows), plain.predict_proba(rows).argmax(axis=1))
    return out


def test_features_of_a_batch_are_the_per_scan_features(model: Path) -> None:
    ad = AdaptivePolicy(model)
    rows = scans(5, 3)
    batch = ad.features_of(rows)
    for r, f in zip(rows, batch, strict=True):
        ad.predict_proba(r[None, :])
        ad._row = r
        z = ad.features
        assert z is not None
        np.testing.assert_allclose(z[:-1], f, atol=1e-6)


def test_a_block_that_changes_the_rehearsal_classes_is_undone_exactly(model: Path) -> None:
    ad = AdaptivePolicy(model, forgetting=1.0, accept_every=5, tolerance=0.0)
    assert ad.rehearsal is not None and len(ad.rehearsal) == 120
    assert ad.rehearsal_agreement() == 1.0
    # Corrections on rehearsal scans themselves, each to a class it is not: the block must
    # change some of their classes, so it is undone.
    z = np.hstack([ad.rehearsal.features[:5], np.ones((5, 1))])
    wrong = (ad.readout_proba(z).argmax(axis=1) + 1) % len(ad.classes)
    w, p = ad.rls.W.copy(), ad.rls.P.copy()
    for i in range(4):
        assert ad.learn(int(wrong[i]), z[i]).accepted
    assert not np.array_equal(ad.rls.W, w) and ad.kept == ad.undone == 0  # pending
    ad.learn(int(wrong[4]), z[4])
    assert ad.undone == 1 and ad.kept == 0
    assert np.array_equal(ad.rls.W, w) and np.array_equal(ad.rls.P, p)
    assert sum(ad.corrections.values()) == 0 and not ad.adapted
    assert ad.rehearsal_agreement() == 1.0

    # The same block with a tolerance that lets it through is kept.
    loose = AdaptivePolicy(model, forgetting=1.0, accept_every=5, tolerance=1.0)
    for i in range(5):
        loose.learn(int(wrong[i]), z[i])
    assert loose.kept == 1 and loose.undone == 0 and loose.adapted
    assert (loose.readout_proba(z).argmax(axis=1) == wrong).mean() >= 0.8
    agree = loose.rehearsal_agreement()
    assert agree is not None and agree < 1.0
    # The drift is in the logits on the rehearsal scans (the same measure for ESN and MLP).
    r = np.hstack([loose.rehearsal.features, np.ones((120, 1))])  # type: ignore[union-attr]
    moved = np.linalg.norm(r @ (loose.rls.W - loose.rls.W0)) / np.linalg.norm(r @ loose.rls.W0)
    assert loose.rls.drift == pytest.approx(moved)
    # The test is of each block against the readout before it: with no tolerance left, a block
    # that teaches rehearsal scans their exported classes back is kept, though the share is
    # still below 1.
    loose.tolerance = 0.0
    back = np.hstack([loose.rehearsal.features[5:15], np.ones((10, 1))])  # type: ignore[union-attr]
    exported = (back @ loose.rls.W0).argmax(axis=1)
    for i in range(5):
        loose.learn(int(exported[i]), back[i])
    now = loose.rehearsal_agreement()
    assert loose.kept == 2 and now is not None and agree <= now < 1.0
    # revert: the exported readout; the counters are the history and stay.
    loose.revert()
    assert np.array_equal(loose.rls.W, loose.rls.W0) and loose.kept == 2
    assert loose.rehearsal_agreement() == 1.0


def test_without_a_buffer_a_block_is_kept_when_it_explains_its_corrections(
    model: Path, tmp_path: Path
) -> None:
    bare = tmp_path / "bare"
    bare.mkdir()
    for name in ("model.onnx", "model.json"):
        (bare / name).write_bytes((model / name).read_bytes())
    ad = AdaptivePolicy(bare, accept_every=4, replay=4)
    assert ad.rehearsal is None and ad.rehearsal_agreement() is None
    rows = scans(8, 21)
    z = np.hstack([ad.features_of(rows), np.ones((8, 1))])
    for i in range(8):
        ad.learn(2, z[i])
    assert ad.kept == 2 and ad.undone == 0 and ad.rls.replayed == 0


def test_rehearsal_keeps_the_training_scans_classes(model: Path, tmp_path: Path) -> None:
    """The same corrections, on new scans, with and without rehearsal: with it the readout
    moves less and the rehearsal scans keep their exported classes at least as well."""
    rows = scans(30, 31)
    outcomes = {}
    for replay in (0, 4):
        ad = AdaptivePolicy(model, forgetting=1.0, replay=replay)
        z = np.hstack([ad.features_of(rows), np.ones((30, 1))])
        taught = ad.readout_proba(z).argmin(axis=1)
        for zi, c in zip(z, taught, strict=True):
            assert ad.learn(int(c), zi).accepted
        assert ad.rls.replayed == 30 * replay and ad.rls.updates == 30
        outcomes[replay] = (ad.rls.drift, ad.rehearsal_agreement())
    assert outcomes[4][0] < outcomes[0][0]
    assert outcomes[4][1] >= outcomes[0][1]
    # save: the buffer goes with the adapted model (the same features), which adapts on.
    ad.save(tmp_path / "adapted")
    again = AdaptivePolicy(tmp_path / "adapted", replay=4)
    assert again.rehearsal is not None and ad.rehearsal is not None
    np.testing.assert_array_equal(again.rehearsal.labels, ad.rehearsal.labels)
    prov = again.meta.training["adapted"]
    assert prov["replay"] == 4 and prov["replayed"] == 120 and prov["undone"] == 0


def test_bad_rehearsal_files_are_refused_naming_the_file(model: Path, tmp_path: Path) -> None:
    d = tmp_path / "m"
    d.mkdir()
    assert read_rehearsal(d, 24, 9) is None
    write_rehearsal(d, np.ones((4, 24)), [0, 1, 2, 3])
    got = read_rehearsal(d, 24, 9)
    assert got is not None and got.features.shape == (4, 24) and len(got) == 4
    with pytest.raises(ModelError, match="do not fit the readout's 16 features"):
        read_rehearsal(d, 16, 9)
    with pytest.raises(ModelError, match="index the model's 3 classes"):
        read_rehearsal(d, 24, 3)
    with rehearsal_path(d).open("wb") as f:  # an object array: pickled, never loaded
        np.savez(f, features=np.array([object()], dtype=object), labels=np.zeros(1, int))
    with pytest.raises(ModelError, match=REHEARSAL_NPZ) as e:
        read_rehearsal(d, 24, 9)
    assert "cannot be read" in str(e.value)
    rehearsal_path(d).write_text("not an npz")
    with pytest.raises(ModelError, match="cannot be read"):
        read_rehearsal(d, 24, 9)
    with rehearsal_path(d).open("wb") as f:
        np.savez(f, features=np.ones((2, 24)))
    with pytest.raises(ModelError, match="'features' and 'labels'"):
        read_rehearsal(d, 24, 9)


def test_sample_rows_shares_the_buffer_between_the_classes() -> None:
    y = np.array([0] * 1000 + [1] * 10 + [2] * 300)
    idx = sample_rows(y, 100, seed=3)
    assert len(idx) == 100 and np.all(np.diff(idx) > 0)
    counts = np.bincount(y[idx], minlength=3)
    assert counts[1] == 10 and counts[0] == 45 and counts[2] == 45
    assert np.array_equal(sample_rows(y, 100, seed=3), idx)
    assert len(sample_rows(y[:50], 100)) == 50
    with pytest.raises(ValueError):
        sample_rows(y, 0)
