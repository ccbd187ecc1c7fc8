"""Laser profiles: the statistics of a real laser's invalid returns, and a model fitted to them.

``aisra-sim laser-profile BAG… -o profile.yaml`` reads the ``LaserScan`` messages of real bags,
measures how their returns go missing (:func:`scan_statistics`, the same function that measures
simulated scans), and fits the simulated laser's :class:`sim.beam_dropouts.DropoutModel` to them
(:func:`fit_model`). A profile file holds both: ``statistics`` (what was measured, for the
record and for checking the fit) and ``model`` (what the simulator draws from). Built-in
profiles live in ``sim/profiles/*.yaml`` and are named without the suffix (``lds01``,
``clean``). docs/reference/simulator.md describes every statistic and how it is estimated.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from aisra.errors import AisraError
from data_tools.masks import BadProfile as _Bad
from data_tools.masks import _map, _num
from data_tools.masks import parse_model as _parse_model
from sim.beam_dropouts import DropoutModel, DropoutProcess

if TYPE_CHECKING:
    from sim.laser import LaserConfig

FORMAT = "aisra-laser-profile/1"
PROFILE_DIR = Path(__file__).resolve().parent / "profiles"
LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"

DEAD_THRESHOLD = 0.95  # a beam invalid in more than this share of scans is "always invalid"
RANGE_BIN_M = 0.5  # width of the bins of the invalid share by range
BRIDGE_MAX_BEAMS = 5  # longest invalid run whose range is estimated from its two neighbours
BRIDGE_REL = 0.15  # ... when those neighbours agree within 15 % (+ 5 cm): one surface
SPURIOUS_JUMP_M = 0.5  # a spurious return is this much farther than its in-scan neighbours
SPURIOUS_CONFIRM_M = 0.2  # ... and no return this near it at beams ±3 in the scans either side
STILL_LINEAR = 0.005  # m/s: odometry this slow (and STILL_ANGULAR) counts as standing still
STILL_ANGULAR = 0.01  # rad/s
NOISE_MAX_DIFF_M = 0.3  # differences above this between still scans are edges, not noise
NOISE_MIN_PAIRS = 200
DEFAULT_DARK_SHARE = 0.15
DEFAULT_DARK_RANGE = 1.5

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]


# Statistics ------------------------------------------------------------------------------


def invalid_mask(ranges: npt.ArrayLike, range_min: float, range_max: float) -> BoolArray:
    """Invalid returns: 0.0 (or below), NaN, ±inf, below ``range_min``, above ``range_max``."""
    r = np.asarray(ranges, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return ~np.isfinite(r) | (r <= 0.0) | (r < range_min) | (r > range_max)


def run_lengths(mask: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Lengths of the maximal runs of True along each row of ``mask`` (rows not wrapped)."""
    m = np.atleast_2d(np.asarray(mask, dtype=bool))
    pad = np.zeros((m.shape[0], 1), dtype=np.int8)
    d = np.diff(np.concatenate([pad, m.astype(np.int8), pad], axis=1), axis=1)
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)
    return np.asarray(ends - starts, dtype=np.int64)


def _runs_rc(mask: BoolArray) -> tuple[npt.NDArray[np.intp], ...]:
    """Rows, start columns and end columns (exclusive) of the True runs of each row."""
    pad = np.zeros((mask.shape[0], 1), dtype=np.int8)
    d = np.diff(np.concatenate([pad, mask.astype(np.int8), pad], axis=1), axis=1)
    rs, cs = np.nonzero(d == 1)
    _, ce = np.nonzero(d == -1)
    return rs, cs, ce


def _quantile(x: npt.ArrayLike, q: float) -> float | None:
    a = np.asarray(x, dtype=np.float64)
    return None if a.size == 0 else round(float(np.quantile(a, q)), 4)


def _r(x: float | None, digits: int = 4) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), digits)


def bearing_sectors(
    share: FloatArray, angle_min: float, angle_increment: float
) -> list[list[float]]:
    """Runs of consecutive beams where ``share`` is True, as ``[start, end]`` degrees (edges)."""
    mask = np.asarray(share, dtype=bool)[None, :]
    _, cs, ce = _runs_rc(mask)
    inc = math.degrees(angle_increment)
    a0 = math.degrees(angle_min)
    return [
        [round(a0 + (s - 0.5) * inc, 3), round(a0 + (e - 0.5) * inc, 3)]
        for s, e in zip(cs, ce, strict=True)
    ]


def scan_statistics(
    sequences: Sequence[npt.ArrayLike],
    *,
    range_min: float,
    range_max: float,
    angle_min: float = 0.0,
    angle_increment: float | None = None,
    still: Sequence[npt.ArrayLike | None] | None = None,
    sector_deg: float = 10.0,
) -> dict[str, Any]:
    """The invalid-return statistics of scans, as a plain (YAML-ready) dict.

    ``sequences`` are arrays ``(scans, beams)`` of consecutive scans (one per bag: persistence
    is counted only within a sequence); ``still`` (optional, one boolean per scan) marks the
    scans taken while the robot stood still, from which the noise is estimated.
    """
    seqs = [np.atleast_2d(np.asarray(s, dtype=np.float64)) for s in sequences]
    seqs = [s for s in seqs if s.size]
    if not seqs:
        raise AisraError("no scans to measure")
    beams = seqs[0].shape[1]
    if any(s.shape[1] != beams for s in seqs):
        raise AisraError("the scans do not all have the same number of beams")
    inc = 2 * math.pi / beams if angle_increment is None else angle_increment
    masks = [invalid_mask(s, range_min, range_max) for s in seqs]
    allm = np.concatenate(masks)
    alls = np.concatenate(seqs)
    n = allm.shape[0]
    per_beam = allm.mean(axis=0)
    runs = run_lengths(allm)

    both = prev = onset = prev_valid = 0
    for m in masks:
        a, b = m[:-1], m[1:]
        both += int((a & b).sum())
        prev += int(a.sum())
        onset += int((~a & b).sum())
        prev_valid += int((~a).sum())

    # invalid share by bearing, in sectors of sector_deg
    deg = math.degrees(angle_min) + math.degrees(inc) * np.arange(beams)
    sector = np.floor((deg - deg[0]) / sector_deg).astype(int)
    by_bearing = [
        round(float(per_beam[sector == k].mean()), 4) for k in range(int(sector.max()) + 1)
    ]

    return {
        "scans": int(n),
        "beams": int(beams),
        "invalid_share": round(float(allm.mean()), 4),
        "invalid_runs_beams": {
            "count": int(runs.size),
            "median": _quantile(runs, 0.5),
            "p90": _quantile(runs, 0.9),
            "mean": _r(float(runs.mean()) if runs.size else None, 3),
        },
        "persistence": _r(both / prev if prev else None),
        "onset": _r(onset / prev_valid if prev_valid else None),
        "always_invalid": {
            "threshold": DEAD_THRESHOLD,
            "beams": int((per_beam > DEAD_THRESHOLD).sum()),
            "sectors_deg": bearing_sectors(per_beam > DEAD_THRESHOLD, angle_min, inc),
        },
        "never_invalid_beams": int((per_beam == 0).sum()),
        "invalid_by_bearing": {
            "start_deg": round(float(deg[0]), 3),
            "sector_deg": sector_deg,
            "share": by_bearing,
        },
        "invalid_by_range": _by_range(alls, allm, range_max),
        "valid_range_m": {
            "p01": _quantile(alls[~allm], 0.01),
            "median": _quantile(alls[~allm], 0.5),
            "p99": _quantile(alls[~allm], 0.99),
        },
        "spurious_far": _spurious(seqs, masks, still),
        "noise": _noise(seqs, masks, still),
    }


def _by_range(ranges: FloatArray, inv: BoolArray, range_max: float) -> dict[str, Any]:
    """Invalid share by the range the return would have had, where the scan tells it.

    An invalid run of at most ``BRIDGE_MAX_BEAMS`` beams between two valid returns that agree
    within ``BRIDGE_REL`` (+ 5 cm) lies on the surface they hit: it gets their mean range.
    share(bin) = bridged invalid in bin / (bridged invalid + valid in bin). A lower bound: long
    runs (open space, dark walls) have no range to put them at.
    """
    edges = np.arange(0.0, range_max + RANGE_BIN_M, RANGE_BIN_M)
    valid_counts = np.histogram(ranges[~inv], bins=edges)[0]
    rs, cs, ce = _runs_rc(inv)
    keep = (cs > 0) & (ce < inv.shape[1]) & (ce - cs <= BRIDGE_MAX_BEAMS)
    rs, cs, ce = rs[keep], cs[keep], ce[keep]
    ra, rb = ranges[rs, cs - 1], ranges[rs, ce]
    same = np.abs(ra - rb) <= BRIDGE_REL * np.minimum(ra, rb) + 0.05
    est = ((ra + rb) / 2)[same]
    length = (ce - cs)[same]
    bridged = np.histogram(est, bins=edges, weights=length)[0]
    total = valid_counts + bridged
    share = [
        None if t == 0 else round(float(b / t), 4) for b, t in zip(bridged, total, strict=True)
    ]
    return {
        "edges_m": [round(float(e), 3) for e in edges],
        "share": share,
        "returns": [int(t) for t in total],
        "bridged_share_of_invalid": _r(float(bridged.sum() / max(int(inv.sum()), 1))),
    }


def _shift(a: npt.NDArray[Any], s: int) -> npt.NDArray[Any]:
    return np.roll(a, s, axis=-1)


def _spurious(
    seqs: list[FloatArray], masks: list[BoolArray], still: Sequence[npt.ArrayLike | None] | None
) -> dict[str, Any]:
    """Valid returns that nothing confirms: farther than all valid in-scan neighbours (±2
    beams) by ``SPURIOUS_JUMP_M`` or with none, and with no valid return within
    ``SPURIOUS_CONFIRM_M`` at beams ±3 in the scan before and the scan after. Only scans whose
    neighbours were taken standing still count when odometry tells (motion moves real returns
    too); otherwise all."""
    found: list[FloatArray] = []
    considered = 0
    used_still = False
    for k, (r, m) in enumerate(zip(seqs, masks, strict=True)):
        if r.shape[0] < 3:
            continue
        rows = np.arange(1, r.shape[0] - 1)
        st = None if still is None or still[k] is None else np.asarray(still[k], dtype=bool)
        if st is not None and (st[:-2] & st[1:-1] & st[2:]).sum() >= 20:
            rows = rows[(st[:-2] & st[1:-1] & st[2:])]
            used_still = True
        v = ~m
        rv = np.where(v, r, np.nan)
        nb = np.stack([_shift(rv, s) for s in (-2, -1, 1, 2)])
        nvalid = np.isfinite(nb).sum(axis=0)
        nbmax = np.fmax.reduce(nb, axis=0)  # NaN where no neighbour is valid
        cand = v & ((nvalid == 0) | (r > np.nan_to_num(nbmax, nan=np.inf) + SPURIOUS_JUMP_M))
        conf = np.zeros_like(v)
        for s in range(-3, 4):
            sh = _shift(rv, s)
            for dt in (-1, 1):
                other = np.roll(sh, -dt, axis=0)  # row i gets row i + dt
                with np.errstate(invalid="ignore"):
                    conf |= np.abs(other - r) < SPURIOUS_CONFIRM_M
        spur = cand & ~conf
        found.append(r[rows][spur[rows]])
        considered += rows.size * r.shape[1]
    got = np.concatenate(found) if found else np.zeros(0)
    return {
        "share": _r(got.size / considered if considered else None, 6),
        "count": int(got.size),
        "from_still_scans": used_still,
        "range_p05_m": _quantile(got, 0.05),
        "range_p95_m": _quantile(got, 0.95),
    }


def _noise(
    seqs: list[FloatArray], masks: list[BoolArray], still: Sequence[npt.ArrayLike | None] | None
) -> dict[str, Any]:
    """σ of valid returns from consecutive scans taken standing still: per beam valid in both,
    d = r_t − r_{t−1}, |d| ≤ ``NOISE_MAX_DIFF_M``; σ = 1.4826 · MAD(d) / √2."""
    diffs: list[FloatArray] = []
    pairs = 0
    for k, (r, m) in enumerate(zip(seqs, masks, strict=True)):
        if still is None or still[k] is None:
            continue
        st = np.asarray(still[k], dtype=bool)
        ok = st[:-1] & st[1:]
        pairs += int(ok.sum())
        both = ~m[:-1][ok] & ~m[1:][ok]
        d = r[1:][ok][both] - r[:-1][ok][both]
        diffs.append(d[np.abs(d) <= NOISE_MAX_DIFF_M])
    d = np.concatenate(diffs) if diffs else np.zeros(0)
    if d.size < NOISE_MIN_PAIRS:
        why = "no odometry" if still is None or all(s is None for s in still) else "too few"
        return {"std_m": None, "differences": int(d.size), "scan_pairs": pairs, "note": why}
    mad = float(np.median(np.abs(d - np.median(d))))
    return {
        "std_m": round(1.4826 * mad / math.sqrt(2), 5),
        "differences": int(d.size),
        "scan_pairs": pairs,
        "note": "consecutive scans standing still",
    }


# Reading bags -----------------------------------------------------------------------------


@dataclass
class BagScans:
    path: Path
    ranges: FloatArray  # (scans, beams)
    times_ns: npt.NDArray[np.int64]
    still: BoolArray | None
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    scan_time: float


def read_bag_scans(
    path: Path | str, topic: str = "/scan", odom_topic: str | None = "/odom"
) -> BagScans:
    """The ``LaserScan`` ranges of ``topic`` and, when ``odom_topic`` is in the bag, whether
    the robot stood still at each scan (the nearest odometry within 0.25 s)."""
    from data_tools import bagread

    path = Path(path)
    ranges: list[npt.NDArray[np.float32]] = []
    times: list[int] = []
    odom: list[tuple[int, float, float]] = []
    geom: tuple[float, float, float, float, float] | None = None
    with bagread.open_bag(path) as reader:
        conns = bagread.connections_for(reader, path, topic, (LASER_SCAN,), "scan")
        oconns = [c for c in reader.connections if odom_topic and c.topic == odom_topic]
        oconns = [c for c in oconns if c.msgtype == ODOMETRY]
        for conn, t, msg in bagread.read_messages(reader, path, conns + oconns):
            if conn.topic == topic and conn.msgtype == LASER_SCAN:
                r = np.asarray(msg.ranges, dtype=np.float32)
                if ranges and r.size != ranges[0].size:
                    raise AisraError(
                        f"scan {len(ranges) + 1} on {topic} has {r.size} beams, the first "
                        f"{ranges[0].size}",
                        path,
                    )
                if geom is None:
                    geom = (
                        float(msg.angle_min),
                        float(msg.angle_increment),
                        float(msg.range_min),
                        float(msg.range_max),
                        float(msg.scan_time),
                    )
                ranges.append(r)
                times.append(int(t))
            else:
                tw = msg.twist.twist
                odom.append((int(t), float(tw.linear.x), float(tw.angular.z)))
    if not ranges or geom is None:
        raise AisraError(f"no scans on {topic}", path)
    tns = np.asarray(times, dtype=np.int64)
    still = None
    if odom:
        o = np.asarray(odom, dtype=np.float64)
        idx = np.clip(np.searchsorted(o[:, 0], tns), 1, len(o) - 1) if len(o) > 1 else None
        if idx is None:
            near = np.zeros(len(tns), dtype=int)
        else:
            left = np.abs(tns - o[idx - 1, 0]) <= np.abs(o[idx, 0] - tns)
            near = np.where(left, idx - 1, idx)
        gap = np.abs(o[near, 0] - tns) <= 0.25e9
        still = gap & (np.abs(o[near, 1]) < STILL_LINEAR) & (np.abs(o[near, 2]) < STILL_ANGULAR)
    return BagScans(path, np.stack(ranges).astype(np.float64), tns, still, *geom)


# The profile --------------------------------------------------------------------------------


@dataclass(frozen=True)
class LaserProfile:
    name: str
    model: DropoutModel
    description: str = ""
    layout: dict[str, Any] | None = field(default=None, compare=True)
    scan_rate_hz: float | None = None
    source: dict[str, Any] | None = None
    statistics: dict[str, Any] | None = None


def _smooth_circular(share: FloatArray, keep: BoolArray, half: int) -> FloatArray:
    """Mean of ``share`` over ±``half`` beams among the ``keep`` beams (circular)."""
    w = keep.astype(np.float64)
    num = sum(np.roll(share * w, s) for s in range(-half, half + 1))
    den = sum(np.roll(w, s) for s in range(-half, half + 1))
    return np.where(den > 0, num / np.maximum(den, 1e-12), 0.0)


def _mask_stats(masks: list[BoolArray]) -> tuple[float, float, float, float]:
    both = prev = 0
    for m in masks:
        both += int((m[:-1] & m[1:]).sum())
        prev += int(m[:-1].sum())
    runs = run_lengths(np.concatenate(masks))
    med = float(np.median(runs)) if runs.size else 0.0
    p90 = float(np.quantile(runs, 0.9)) if runs.size else 0.0
    return (both / prev if prev else 0.0, med, p90, float(np.concatenate(masks).mean()))


RHO_GRID = (0.0, 0.5, 0.7, 0.8, 0.86, 0.9, 0.93, 0.95, 0.965, 0.975, 0.985, 0.99)
WIDTH_GRID = (0.0, 1.0, 2.0, 3.0, 5.0, 8.0, 12.0, 20.0)
FLICKER_GRID = (0.0, 0.05, 0.1, 0.2, 0.35, 0.5)


def fit_model(
    masks: Sequence[BoolArray],
    *,
    angle_min: float,
    angle_increment: float,
    valid_ranges: npt.ArrayLike,
    name: str,
    dark_share: float = DEFAULT_DARK_SHARE,
    dark_range_m: float = DEFAULT_DARK_RANGE,
    spurious: dict[str, Any] | None = None,
    noise_std: float | None = None,
    calibration_scans: int = 600,
) -> tuple[DropoutModel, dict[str, Any]]:
    """A :class:`DropoutModel` for invalid-return ``masks`` (one ``(scans, beams)`` per bag).

    Dead sectors are the runs of beams invalid more than ``DEAD_THRESHOLD`` of the time. The
    other beams' invalid shares, smoothed over ±2 beams, less the share dark surfaces are
    expected to take (``dark_share`` × the share of valid returns beyond ``dark_range_m``), are
    the field's ``dropout_by_bearing``. Its time correlation, bearing correlation and flicker
    are the point of a grid (``RHO_GRID`` × ``WIDTH_GRID`` × ``FLICKER_GRID``, searched one
    coordinate at a time) whose simulated masks (seed 0) come nearest to the measured
    persistence and run-length median and 90th percentile. Returns the model and the
    calibration's result (targets and what the chosen point gives).
    """
    ms = [np.asarray(m, dtype=bool) for m in masks]
    allm = np.concatenate(ms)
    beams = allm.shape[1]
    per_beam = allm.mean(axis=0)
    dead = per_beam > DEAD_THRESHOLD
    vr = np.asarray(valid_ranges, dtype=np.float64)
    beyond = float((vr > dark_range_m).mean()) if vr.size else 0.0
    p_dark = dark_share * beyond
    smooth = _smooth_circular(per_beam, ~dead, 2)
    p_field = np.clip(1.0 - (1.0 - smooth) / max(1.0 - p_dark, 1e-6), 0.0, 0.99)
    p_field = np.where(dead, 0.0, p_field)
    base = DropoutModel(
        name=name,
        bearing_start_deg=round(math.degrees(angle_min), 4),
        bearing_step_deg=round(math.degrees(angle_increment), 6),
        dropout_by_bearing=tuple(round(float(p), 4) for p in p_field),
        dead_sectors_deg=tuple(
            (float(a), float(b)) for a, b in bearing_sectors(dead, angle_min, angle_increment)
        ),
        dark_share=dark_share,
        dark_range_m=dark_range_m,
        spurious_share=float((spurious or {}).get("share") or 0.0),
        spurious_min_m=float((spurious or {}).get("range_p05_m") or 2.0),
        spurious_max_m=float((spurious or {}).get("range_p95_m") or 3.5),
        noise_std=noise_std,
    )
    target = _mask_stats(ms)
    angles = angle_min + angle_increment * np.arange(beams)
    tried: dict[tuple[float, float, float], tuple[float, tuple[float, float, float, float]]] = {}

    def loss(point: tuple[float, float, float]) -> float:
        if point not in tried:
            rho, width, flicker = point
            cand = dataclasses.replace(
                base, time_correlation=rho, bearing_correlation_deg=width, flicker=flicker
            )
            proc = DropoutProcess(cand, angles)
            got = _mask_stats([proc.draw_many(calibration_scans, np.random.default_rng(0))])
            tried[point] = (
                ((got[0] - target[0]) / 0.02) ** 2
                + (math.log(max(got[1], 0.5) / max(target[1], 0.5)) / 0.2) ** 2
                + (math.log(max(got[2], 0.5) / max(target[2], 0.5)) / 0.2) ** 2,
                got,
            )
        return tried[point][0]

    # coordinate descent over the grids, from the middle, until no coordinate improves
    point = (0.9, 3.0, 0.1)
    for _ in range(6):
        before = point
        for axis, grid in enumerate((RHO_GRID, WIDTH_GRID, FLICKER_GRID)):
            options: list[tuple[float, float, float]] = []
            for g in grid:
                q = list(point)
                q[axis] = g
                options.append((q[0], q[1], q[2]))
            point = min(options, key=loss)
        if point == before:
            break
    rho, width, flicker = point
    got = tried[point][1]
    model = dataclasses.replace(
        base, time_correlation=rho, bearing_correlation_deg=width, flicker=flicker
    )
    keys = ("persistence", "run_median", "run_p90", "invalid_share")
    calib = {
        "expected_dark_share": round(p_dark, 4),
        "target": {k: round(v, 4) for k, v in zip(keys, target, strict=True)},
        "fitted_field": {k: round(v, 4) for k, v in zip(keys, got, strict=True)},
    }
    return model, calib


def profile_from_bags(
    paths: Sequence[Path | str],
    *,
    name: str,
    topic: str = "/scan",
    odom_topic: str | None = "/odom",
    dark_share: float = DEFAULT_DARK_SHARE,
    dark_range_m: float = DEFAULT_DARK_RANGE,
    description: str = "",
) -> LaserProfile:
    """Measure the bags' scans and fit a model to them (see :func:`fit_model`)."""
    if not 0.0 <= dark_share <= 1.0:
        raise AisraError(f"--dark-share must be in [0, 1], got {dark_share}")
    if not dark_range_m >= 0.0:
        raise AisraError(f"--dark-range must be ≥ 0, got {dark_range_m}")
    bags = [read_bag_scans(p, topic, odom_topic) for p in paths]
    first = bags[0]
    for b in bags[1:]:
        if b.ranges.shape[1] != first.ranges.shape[1] or not math.isclose(
            b.angle_increment, first.angle_increment, rel_tol=1e-4
        ):
            raise AisraError(
                f"its scans ({b.ranges.shape[1]} beams, {math.degrees(b.angle_increment):.4g}°) "
                f"differ from {first.path}'s ({first.ranges.shape[1]} beams, "
                f"{math.degrees(first.angle_increment):.4g}°); profile one laser at a time",
                b.path,
            )
    rmin, rmax = first.range_min, first.range_max
    stats = scan_statistics(
        [b.ranges for b in bags],
        range_min=rmin,
        range_max=rmax,
        angle_min=first.angle_min,
        angle_increment=first.angle_increment,
        still=[b.still for b in bags],
    )
    masks = [invalid_mask(b.ranges, rmin, rmax) for b in bags]
    valid = np.concatenate([b.ranges[~m] for b, m in zip(bags, masks, strict=True)])
    gaps = np.concatenate([np.diff(b.times_ns) for b in bags]) / 1e9
    rate = _r(1.0 / float(np.median(gaps)), 3) if gaps.size and np.median(gaps) > 0 else None
    model, calib = fit_model(
        masks,
        angle_min=first.angle_min,
        angle_increment=first.angle_increment,
        valid_ranges=valid,
        name=name,
        dark_share=dark_share,
        dark_range_m=dark_range_m,
        spurious=stats["spurious_far"],
        noise_std=stats["noise"]["std_m"],
    )
    stats["calibration"] = calib
    layout = {
        "beams": int(first.ranges.shape[1]),
        "angle_min_deg": round(math.degrees(first.angle_min), 4),
        "angle_increment_deg": round(math.degrees(first.angle_increment), 6),
        "range_min_m": round(rmin, 4),
        "range_max_m": round(rmax, 4),
        "scan_time_s": round(first.scan_time, 4),
    }
    source = {
        "bags": [str(Path(b.path).name) for b in bags],
        "topic": topic,
        "scans": int(sum(len(b.ranges) for b in bags)),
        "seconds": round(float(sum((b.times_ns[-1] - b.times_ns[0]) / 1e9 for b in bags)), 2),
        "odometry": any(b.still is not None for b in bags),
    }
    return LaserProfile(
        name=name,
        model=model,
        description=description,
        layout=layout,
        scan_rate_hz=rate,
        source=source,
        statistics=stats,
    )


# YAML -------------------------------------------------------------------------------------


def model_to_dict(m: DropoutModel) -> dict[str, Any]:
    return {
        "dead_sectors_deg": [[a, b] for a, b in m.dead_sectors_deg],
        "dropout_by_bearing": {
            "start_deg": m.bearing_start_deg,
            "step_deg": m.bearing_step_deg,
            "share": list(m.dropout_by_bearing),
        },
        "time_correlation": m.time_correlation,
        "bearing_correlation_deg": m.bearing_correlation_deg,
        "flicker": m.flicker,
        "dark": {
            "share": m.dark_share,
            "range_m": m.dark_range_m,
            "tile_m": m.dark_tile_m,
            "seed": m.dark_seed,
        },
        "spurious": {
            "share": m.spurious_share,
            "min_m": m.spurious_min_m,
            "max_m": m.spurious_max_m,
        },
        "glancing": {"angle_deg": m.glancing_deg, "share": m.glancing_share},
        "noise_std_m": m.noise_std,
    }


def _plain(v: Any) -> Any:
    """``v`` with numpy scalars and tuples made plain Python (for YAML)."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def profile_to_dict(p: LaserProfile) -> dict[str, Any]:
    out: dict[str, Any] = {"format": FORMAT, "name": p.name}
    if p.description:
        out["description"] = p.description
    if p.source is not None:
        out["source"] = p.source
    if p.layout is not None:
        out["layout"] = p.layout
    if p.scan_rate_hz is not None:
        out["scan_rate_hz"] = p.scan_rate_hz
    out["model"] = model_to_dict(p.model)
    if p.statistics is not None:
        out["statistics"] = p.statistics
    return dict(_plain(out))


def dump_profile(p: LaserProfile) -> str:
    import yaml

    head = (
        f"# AISRA laser profile {p.name!r}: `model` is what the simulator draws from, "
        "`statistics` what was measured (docs/reference/simulator.md)\n"
    )
    return head + yaml.safe_dump(
        profile_to_dict(p), sort_keys=False, default_flow_style=None, width=100
    )


def save_profile(p: LaserProfile, path: Path | str) -> Path:
    """Write ``p`` as YAML (atomically; an existing file is refused)."""
    from aisra.atomic import write_text

    path = Path(path)
    if path.exists():
        raise AisraError("exists already; not overwriting", path)
    write_text(path, dump_profile(p))
    return path


# The model section is parsed by data_tools.masks (one parser for the simulator and training).


def parse_profile(data: Any, path: Path | str | None = None) -> LaserProfile:
    """A profile from its YAML contents; anything wrong is one :class:`AisraError` line."""
    try:
        top = _map(
            data,
            "the profile",
            {
                "format",
                "name",
                "description",
                "source",
                "layout",
                "scan_rate_hz",
                "model",
                "statistics",
            },
        )
        if not top:
            raise _Bad("empty; expected a mapping with format, name and model")
        if top.get("format") != FORMAT:
            raise _Bad(f"format must be {FORMAT!r}, got {top.get('format')!r}")
        name = top.get("name")
        if not isinstance(name, str) or not name.strip():
            raise _Bad("name must be a non-empty string")
        if "model" not in top:
            raise _Bad("no model")
        model = _parse_model(top["model"], name)
        rate = top.get("scan_rate_hz")
        desc = top.get("description", "")
        if not isinstance(desc, str):
            raise _Bad("description must be a string")
        for key in ("source", "layout", "statistics"):
            if top.get(key) is not None and not isinstance(top[key], dict):
                raise _Bad(f"{key} must be a mapping")
        return LaserProfile(
            name=name,
            model=model,
            description=desc,
            layout=top.get("layout"),
            scan_rate_hz=None if rate is None else _num(rate, "scan_rate_hz", 1e-6),
            source=top.get("source"),
            statistics=top.get("statistics"),
        )
    except _Bad as e:
        raise AisraError(f"bad laser profile: {e}", path) from None


def builtin_profiles() -> list[str]:
    return sorted(p.stem for p in PROFILE_DIR.glob("*.yaml"))


def load_profile(spec: Path | str) -> LaserProfile:
    """A profile from a YAML path or a built-in name (``sim/profiles/NAME.yaml``)."""
    import yaml

    text = str(spec)
    path = Path(text)
    if not path.exists():
        if "/" not in text and "\\" not in text and path.suffix not in (".yaml", ".yml"):
            if text in builtin_profiles():
                path = PROFILE_DIR / f"{text}.yaml"
            else:
                raise AisraError(
                    f"unknown laser profile {text!r}: not a file, and the built-in ones are "
                    f"{', '.join(builtin_profiles())}"
                )
        else:
            raise AisraError("no such laser profile file", path)
    if path.is_dir():
        raise AisraError("a directory, not a laser profile YAML", path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise AisraError("bad laser profile: not a text file", path) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise AisraError(f"bad laser profile: not valid YAML{where}", path) from None
    except OSError as e:
        raise AisraError(f"cannot read: {e.strerror or e}", path) from None
    return parse_profile(data, path)


def apply_profile(config: LaserConfig, profile: LaserProfile | None) -> LaserConfig:
    """``config`` with ``profile``'s model in place of its independent dropouts (and its noise,
    when the profile has one). ``None`` leaves ``config`` as it is."""
    if profile is None:
        return config
    m = profile.model
    noise = config.noise_std if m.noise_std is None else m.noise_std
    return dataclasses.replace(config, dropout=0.0, dropout_model=m, noise_std=noise)
