"""A mask library: the invalid-return masks of real recordings, without their ranges.

``aisra-extract masks BAG… -o masks.npz`` reads every ``LaserScan`` of a topic and keeps, per
scan, only which returns were invalid (the one definition, :func:`aisra.scan.valid_returns`: 0.0,
NaN, ±inf, below ``range_min``, above ``range_max``). ``aisra-train --augment dropout --masks
masks.npz`` lays them over training scans instead of masks drawn from a laser profile's model
(:mod:`training.augment_dropout`), so a model learns the real laser's own holes.

The file is a NumPy ``.npz`` read with ``allow_pickle=False`` (no object arrays):

- ``format``: ``"aisra-mask-library/1"``;
- ``bits``: uint8 ``(scans, ⌈beams/8⌉)``, each scan's mask bit-packed along the beams
  (``np.packbits``, big bit order; True = invalid);
- ``layout``: float64 ``[beams, angle_min, angle_increment]`` (rad, the laser's own frame);
- ``recording``: int32 ``(scans,)``, the index of each scan's recording in ``names``;
- ``names``: the recordings (bag names), a unicode array.

Scans keep their order, so consecutive masks of one recording keep the real laser's persistence
from scan to scan. :meth:`MaskLibrary.resampled` maps the masks onto a canonical grid of any beam
count exactly as ``aisra-extract`` maps a scan (:func:`aisra.scan.preprocess_scan`): a canonical
beam is invalid when every sensor beam in its bin is (or none covers it).
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from aisra.atomic import write_bytes
from aisra.errors import AisraError
from aisra.scan import ScanGeometry, preprocess_scan, valid_returns

FORMAT = "aisra-mask-library/1"
LASER_SCAN = "sensor_msgs/msg/LaserScan"

BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class MaskLibrary:
    """Invalid-return masks ``(scans, beams)`` of real recordings, in their order."""

    masks: BoolArray
    angle_min: float
    angle_increment: float
    recording: npt.NDArray[np.int32]
    names: tuple[str, ...]
    _cache: dict[int, BoolArray] = field(default_factory=dict, compare=False, repr=False)

    @property
    def beams(self) -> int:
        return int(self.masks.shape[1])

    def __len__(self) -> int:
        return int(self.masks.shape[0])

    def runs(self) -> list[tuple[int, int]]:
        """``[start, end)`` of each recording's consecutive scans."""
        r = self.recording
        if r.size == 0:
            return []
        cuts = np.flatnonzero(np.diff(r)) + 1
        starts = np.concatenate([[0], cuts])
        ends = np.concatenate([cuts, [r.size]])
        return [(int(a), int(b)) for a, b in zip(starts, ends, strict=True)]

    def resampled(self, beams: int) -> BoolArray:
        """The masks on the canonical grid of ``beams`` (beam ``i`` at ``i·360/beams``°),
        as preprocessing maps a scan of this layout."""
        if beams == self.beams and self.angle_min == 0.0 and self._is_full_circle():
            return self.masks
        if beams not in self._cache:
            g = ScanGeometry(self.angle_min, self.angle_increment, self.beams, 0.5, 2.0)
            ranges = np.where(self.masks, 0.0, 1.0).astype(np.float32)
            out = preprocess_scan(ranges, g, beams=beams, invalid_value=-1.0)
            self._cache[beams] = np.asarray(out.ranges < 0, dtype=bool)
        return self._cache[beams]

    def _is_full_circle(self) -> bool:
        return bool(np.isclose(self.angle_increment * self.beams, 2.0 * np.pi, rtol=1e-6))

    def draw(
        self, n: int, beams: int, seed: int | np.random.Generator = 0, sequence: int = 0
    ) -> BoolArray:
        """``n`` masks ``(n, beams)`` of consecutive real scans: runs of ``sequence`` rows (0: one
        run of ``n``), each filled from a random place in a recording (chosen by its length)
        onward, continuing at another random place when the recording ends. The same seed gives
        the same masks."""
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        src = self.resampled(beams)
        runs = self.runs()
        if not runs:
            raise AisraError("the mask library holds no scans")
        lengths = np.asarray([b - a for a, b in runs], dtype=np.float64)
        p = lengths / lengths.sum()
        out = np.empty((n, beams), dtype=bool)
        run = n if sequence <= 0 else sequence
        done = 0
        while done < n:
            want = min(run, n - done)
            while want > 0:
                a, b = runs[int(rng.choice(len(runs), p=p))]
                # where the run fits in the recording, anywhere it fits; else anywhere
                start = int(rng.integers(a, b - want + 1 if b - want > a else b))
                k = min(want, b - start)
                out[done : done + k] = src[start : start + k]
                done += k
                want -= k
        return out


def masks_from_ranges(ranges: npt.ArrayLike, range_min: float, range_max: float) -> BoolArray:
    """Which returns are invalid (True), by :func:`aisra.scan.valid_returns`."""
    r = np.asarray(ranges, dtype=np.float32)
    g = ScanGeometry(0.0, 1.0, int(r.shape[-1]), float(range_min), float(range_max))
    return ~valid_returns(r, g)


def read_bag_masks(path: Path | str, topic: str = "/scan") -> tuple[BoolArray, float, float]:
    """The invalid masks ``(scans, beams)`` of ``topic`` in a bag, and its angle_min and
    angle_increment (rad); every scan must have the first one's beams and step."""
    from data_tools import bagread

    path = Path(path)
    rows: list[BoolArray] = []
    layout: tuple[int, float, float] | None = None
    with bagread.open_bag(path) as reader:
        conns = bagread.connections_for(reader, path, topic, (LASER_SCAN,), "scan")
        for _conn, _t, msg in bagread.read_messages(reader, path, conns):
            r = np.asarray(msg.ranges, dtype=np.float32)
            here = (r.size, float(msg.angle_min), float(msg.angle_increment))
            if layout is None:
                layout = here
            elif here[0] != layout[0] or not np.isclose(here[2], layout[2], rtol=1e-6):
                raise AisraError(
                    f"scan {len(rows) + 1} on {topic} has {here[0]} beams of "
                    f"{np.degrees(here[2]):.4g}°, the first {layout[0]} of "
                    f"{np.degrees(layout[2]):.4g}°; one laser per library",
                    path,
                )
            rows.append(masks_from_ranges(r, msg.range_min, msg.range_max))
    if layout is None or not rows:
        raise AisraError(f"no scans on {topic}", path)
    return np.stack(rows), layout[1], layout[2]


def library_from_bags(bags: Sequence[Path | str], topic: str = "/scan") -> MaskLibrary:
    """A :class:`MaskLibrary` of every scan of ``topic`` in ``bags`` (one laser: same beams and
    step in all of them)."""
    parts: list[BoolArray] = []
    rec: list[npt.NDArray[np.int32]] = []
    first: tuple[int, float, float] | None = None
    for i, bag in enumerate(bags):
        m, amin, inc = read_bag_masks(bag, topic)
        here = (m.shape[1], amin, inc)
        if first is None:
            first = here
        elif here[0] != first[0] or not np.isclose(here[2], first[2], rtol=1e-6):
            raise AisraError(
                f"has {here[0]} beams of {np.degrees(inc):.4g}°, the first bag {first[0]} of "
                f"{np.degrees(first[2]):.4g}°; one laser per library",
                bag,
            )
        parts.append(m)
        rec.append(np.full(len(m), i, dtype=np.int32))
    if first is None:
        raise AisraError("no bags given")
    return MaskLibrary(
        np.concatenate(parts),
        first[1],
        first[2],
        np.concatenate(rec),
        tuple(Path(b).name for b in bags),
    )


def save_library(lib: MaskLibrary, path: Path | str) -> Path:
    """Write ``lib`` as ``.npz`` (atomically: nothing under the final name on failure)."""
    path = Path(path)
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        format=np.asarray(FORMAT),
        bits=np.packbits(lib.masks, axis=1),
        layout=np.asarray([lib.beams, lib.angle_min, lib.angle_increment], dtype=np.float64),
        recording=lib.recording.astype(np.int32),
        names=np.asarray(lib.names, dtype=str),
    )
    write_bytes(path, buf.getvalue())
    return path


def load_library(path: Path | str) -> MaskLibrary:
    """A mask library written by :func:`save_library`; anything wrong is one
    :class:`AisraError` line naming the file."""
    path = Path(path)
    if not path.is_file():
        raise AisraError("no such mask library file", path)

    def bad(what: str) -> AisraError:
        return AisraError(f"bad mask library: {what}", path)

    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise bad(f"not an .npz file of arrays ({why})") from None
    fmt = str(data["format"]) if "format" in data else None
    if fmt != FORMAT:
        raise bad(f"format is {fmt!r}, expected {FORMAT!r}")
    missing = [k for k in ("bits", "layout", "recording", "names") if k not in data]
    if missing:
        raise bad(f"no {missing[0]!r} array")
    layout, bits, rec, names = data["layout"], data["bits"], data["recording"], data["names"]
    if layout.shape != (3,) or not np.all(np.isfinite(layout)):
        raise bad("layout must be [beams, angle_min, angle_increment]")
    beams = int(layout[0])
    if beams < 1 or beams != layout[0] or layout[2] == 0:
        raise bad(f"layout {layout.tolist()} has no beams or a zero angle_increment")
    if bits.dtype != np.uint8 or bits.ndim != 2 or bits.shape[1] != -(-beams // 8):
        raise bad(f"bits must be uint8 (scans, {-(-beams // 8)}) for {beams} beams")
    if rec.shape != (bits.shape[0],) or not np.issubdtype(rec.dtype, np.integer):
        raise bad("recording must be one integer per scan")
    if names.ndim != 1 or names.dtype.kind != "U":
        raise bad("names must be a list of strings")
    if rec.size and (rec.min() < 0 or rec.max() >= names.size):
        raise bad("a scan's recording index is outside names")
    masks = np.unpackbits(bits, axis=1, count=beams).astype(bool)
    return MaskLibrary(
        masks, float(layout[1]), float(layout[2]), rec.astype(np.int32), tuple(names.tolist())
    )


__all__ = [
    "FORMAT",
    "MaskLibrary",
    "library_from_bags",
    "load_library",
    "masks_from_ranges",
    "read_bag_masks",
    "save_library",
]
