"""``aisra-extract masks``: a library of the invalid-return masks of real bags, without their
ranges, bit-packed in an .npz read with allow_pickle=False; resampled to another beam count as
aisra-extract resamples a scan; drawn in runs of consecutive scans of one recording."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from aisra.errors import AisraError
from data_tools.bagwrite import BagWriter
from data_tools.cli import main
from data_tools.mask_library import FORMAT, MaskLibrary, load_library

T0 = 1_767_225_600 * 1_000_000_000
REAL = Path(__file__).resolve().parents[3] / "shared" / "data" / "real"
NEATO = REAL / "neato_keyboard_ros2"


def pattern(n: int, beams: int) -> np.ndarray:
    """The known invalid pattern: a dead sector (beams 100–119), a run of 5 beams that moves
    one beam per scan, and every 7th beam of every 3rd scan."""
    inv = np.zeros((n, beams), dtype=bool)
    inv[:, 100:120] = True
    for i in range(n):
        inv[i, (200 + i + np.arange(5)) % beams] = True
        if i % 3 == 0:
            inv[i, ::7] = True
    return inv


def write_bag(path: Path, inv: np.ndarray, angle_min: float = -math.pi) -> Path:
    """Scans whose invalid returns are ``inv``, written every way a laser reports them: 0.0,
    NaN, inf, below range_min, above range_max."""
    n, beams = inv.shape
    kinds = np.array([0.0, np.nan, np.inf, 0.05, 9.0], dtype=np.float32)
    with BagWriter(path) as w:
        for i in range(n):
            r = np.full(beams, 1.5, dtype=np.float32)
            bad = np.flatnonzero(inv[i])
            r[bad] = kinds[(bad + i) % kinds.size]
            w.write_scan(
                "/scan",
                T0 + i * 200_000_000,
                r,
                angle_min=angle_min,
                angle_increment=2 * math.pi / beams,
                range_min=0.12,
                range_max=3.5,
            )
    return path


def test_masks_of_a_bag_with_a_known_pattern(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    inv = pattern(30, 360)
    bag = write_bag(tmp_path / "a.bag", inv)
    out = tmp_path / "lib.npz"
    assert main(["masks", str(bag), str(bag), "-o", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["scans"] == 60 and summary["beams"] == 360 and summary["recordings"] == 2
    with np.load(out, allow_pickle=False) as z:  # plain arrays, no pickle
        assert str(z["format"]) == FORMAT
        assert z["bits"].dtype == np.uint8 and z["bits"].shape == (60, 45)  # bit-packed
        assert "ranges" not in z.files
    lib = load_library(out)
    np.testing.assert_array_equal(lib.masks, np.vstack([inv, inv]))
    assert lib.beams == 360 and lib.angle_min == pytest.approx(-math.pi)
    assert lib.runs() == [(0, 30), (30, 60)] and lib.names == ("a.bag", "a.bag")
    # On the canonical grid (beam 0 ahead) the beams shift by 180 (angle_min = -π)...
    np.testing.assert_array_equal(lib.resampled(360)[:30], np.roll(inv, -180, axis=1))
    # ... and on 180 beams exactly as aisra-extract resamples the bag's own ranges (a canonical
    # beam is invalid only when every sensor beam of its bin is): the dead sector stays dead,
    # the single invalid beams of every 3rd scan mostly vanish.
    from aisra.scan import ScanGeometry, preprocess_scan
    from sim.profile import read_bag_scans

    scans = read_bag_scans(bag, odom_topic=None)
    g = ScanGeometry(scans.angle_min, scans.angle_increment, 360, 0.12, 3.5)
    want = preprocess_scan(scans.ranges, g, beams=180, invalid_value=-1.0).ranges < 0
    r180 = lib.resampled(180)[:30]
    np.testing.assert_array_equal(r180, want)
    assert r180[:, 141:150].all()  # sensor beams 100-119: bearings -80°..-61°, bins 140-149
    assert r180.mean() < inv.mean()


def test_draw_keeps_consecutive_scans_of_one_recording() -> None:
    n, beams = 40, 64
    masks = np.zeros((2 * n, beams), dtype=bool)
    masks[np.arange(2 * n), np.arange(2 * n) % beams] = True  # row i: beam i % 64 invalid
    lib = MaskLibrary(
        masks,
        0.0,
        2 * math.pi / beams,
        np.repeat(np.arange(2, dtype=np.int32), n),
        ("a", "b"),
    )
    drawn = lib.draw(200, beams, seed=4, sequence=25)
    src = drawn.argmax(axis=1)  # which library row each drawn mask is (mod 64)
    assert drawn.sum(axis=1).tolist() == [1] * 200
    steps = np.diff(src) % beams
    # within each run of 25, rows follow one another (step 1) except where a recording ended
    inside = np.ones(199, dtype=bool)
    inside[24::25] = False
    assert (steps[inside] == 1).mean() > 0.9
    np.testing.assert_array_equal(drawn, lib.draw(200, beams, seed=4, sequence=25))
    assert not np.array_equal(drawn, lib.draw(200, beams, seed=5, sequence=25))
    # one run longer than any recording: pieces from random places, other seeds other places
    long = [lib.draw(200, beams, seed=s).argmax(axis=1) for s in (1, 2)]
    assert not np.array_equal(long[0], long[1])
    assert all((np.diff(r) % beams == 1).mean() > 0.9 for r in long)


@pytest.mark.parametrize(
    "content, message",
    [
        (b"not a zip", "not an .npz file"),
        (None, "format is"),
    ],
)
def test_bad_libraries_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes | None, message: str
) -> None:
    from data_tools.mask_library import load_library as load
    from training.cli import main as train_main

    bad = tmp_path / "bad.npz"
    if content is None:
        np.savez(bad, format=np.asarray("something/1"))
    else:
        bad.write_bytes(content)
    with pytest.raises(AisraError, match=message):
        load(bad)
    argv = [str(tmp_path / "no_dataset"), "-o", str(tmp_path / "m"), "--augment", "dropout"]
    assert train_main([*argv, "--masks", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bad) in err and message in err
    assert not (tmp_path / "m").exists()


def test_masks_refuses_to_overwrite_and_other_suffixes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = write_bag(tmp_path / "a.bag", pattern(3, 360))
    out = tmp_path / "lib.npz"
    out.write_bytes(b"keep")
    assert main(["masks", str(bag), "-o", str(out)]) == 2
    assert "exists already" in capsys.readouterr().err and out.read_bytes() == b"keep"
    assert main(["masks", str(bag), "-o", str(tmp_path / "lib.json")]) == 2
    assert ".npz" in capsys.readouterr().err and not (tmp_path / "lib.json").exists()


@pytest.mark.skipif(not NEATO.exists(), reason="needs ../shared/data/real (the real recordings)")
def test_the_real_neato_recording(tmp_path: Path) -> None:
    from sim.profile import invalid_mask, read_bag_scans

    out = tmp_path / "neato.npz"
    assert main(["masks", str(NEATO), "-o", str(out)]) == 0
    lib = load_library(out)
    scans = read_bag_scans(NEATO, odom_topic=None)
    want = invalid_mask(scans.ranges, scans.range_min, scans.range_max)
    np.testing.assert_array_equal(lib.masks, want)  # the same invalid returns as the profile fit
    assert lib.masks.shape == (243, 361) and 0.6 < lib.masks.mean() < 0.7
    on360 = lib.resampled(360)
    assert abs(on360.mean() - lib.masks.mean()) < 0.01
    # Runs of real consecutive masks keep the recording's persistence (0.90 measured).
    real = (want[1:] & want[:-1]).sum() / want[:-1].sum()
    drawn = lib.draw(2000, 360, seed=0, sequence=100)
    pairs = np.ones(1999, dtype=bool)
    pairs[99::100] = False
    a, b = drawn[:-1][pairs], drawn[1:][pairs]
    assert abs((a & b).sum() / a.sum() - real) < 0.03
