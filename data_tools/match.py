"""Joining scans with label messages: the nearest label in time, or the command being held.

``nearest`` suits label topics published continuously (a joystick with ``autorepeat_rate``,
odometry): each scan takes the label message nearest to it within ``--tolerance``.

``last`` suits commands published only when they change or while a key is pressed
(``teleop_twist_keyboard``, ``joy_node`` without autorepeat): the robot keeps executing the last
command, so each scan takes the latest label message at or before it, as long as that message is
at most ``--max-age`` old. Both bounds are inclusive: a command stamped exactly with the scan
(age 0) labels it, and so does one exactly ``--max-age`` old; one nanosecond older does not.

Both are one pandas ``merge_asof`` over the sorted stamps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import pandas as pd

MatchKind = Literal["nearest", "last"]
MATCH_KINDS: tuple[MatchKind, ...] = ("nearest", "last")

# Drop reasons (keys of report.json's scans.dropped).
DROP_NO_LABEL = "no_label_within_tolerance"  # nearest
DROP_BEFORE_FIRST = "no_label_before_scan"  # last: the scan precedes every label message
DROP_TOO_OLD = "label_older_than_max_age"  # last: the latest label is older than --max-age
DROP_REASONS: dict[MatchKind, tuple[str, ...]] = {
    "nearest": (DROP_NO_LABEL,),
    "last": (DROP_BEFORE_FIRST, DROP_TOO_OLD),
}
REASON_TEXT = {
    DROP_NO_LABEL: "no label within --tolerance",
    DROP_BEFORE_FIRST: "no label before the scan",
    DROP_TOO_OLD: "label older than --max-age",
}

# Codes in the array :func:`match` returns for scans left without a label.
NO_LABEL = -1  # nearest: nothing within the tolerance; last: nothing at or before the scan
TOO_OLD = -2  # last: the latest label is older than max_age


@dataclass(frozen=True)
class MatchRule:
    kind: MatchKind = "nearest"
    tolerance_s: float = 0.1  # nearest
    max_age_s: float = 1.0  # last; math.inf: no limit

    def describe(self) -> str:
        if self.kind == "nearest":
            return f"nearest label within {self.tolerance_s:g} s"
        age = "any age" if math.isinf(self.max_age_s) else f"at most {self.max_age_s:g} s old"
        return f"latest label before the scan, {age}"


def _ns(seconds: float) -> int | None:
    return None if math.isinf(seconds) else round(seconds * 1e9)


def match_rows(
    scan_stamps: npt.NDArray[np.int64], labels: pd.DataFrame, rule: MatchRule
) -> npt.NDArray[np.int64]:
    """Row of ``labels`` that labels each scan under ``rule``, or :data:`NO_LABEL` /
    :data:`TOO_OLD`.

    ``labels`` has ``stamp_ns`` (sorted); scans may come in any order.
    """
    n = len(scan_stamps)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if labels.empty:
        return np.full(n, NO_LABEL, dtype=np.int64)
    order = np.argsort(scan_stamps, kind="stable")
    left = pd.DataFrame({"stamp_ns": scan_stamps[order]})
    right = pd.DataFrame(
        {"stamp_ns": labels["stamp_ns"].to_numpy(), "row": np.arange(len(labels), dtype=np.int64)}
    )
    last = rule.kind == "last"
    merged = pd.merge_asof(
        left,
        right,
        on="stamp_ns",
        direction="backward" if last else "nearest",
        tolerance=_ns(rule.max_age_s if last else rule.tolerance_s),
    )
    rows = merged["row"].fillna(NO_LABEL).to_numpy(dtype=np.int64, copy=True)
    if last:
        # Unlabelled after the first label message: its latest label was too old.
        first = int(right["stamp_ns"].iloc[0])
        rows[(rows == NO_LABEL) & (left["stamp_ns"].to_numpy() >= first)] = TOO_OLD
    out = np.empty(n, dtype=np.int64)
    out[order] = rows
    return out


def classes_of(rows: npt.NDArray[np.int64], labels: pd.DataFrame) -> npt.NDArray[np.int64]:
    """The class index of each matched row (:func:`match_rows`), the codes kept as they are."""
    cls = labels["class_index"].to_numpy(dtype=np.int64)
    return np.where(rows >= 0, cls[np.maximum(rows, 0)] if len(cls) else rows, rows)


def match(
    scan_stamps: npt.NDArray[np.int64], labels: pd.DataFrame, rule: MatchRule
) -> npt.NDArray[np.int64]:
    """Class index of each scan's label under ``rule``, or :data:`NO_LABEL` / :data:`TOO_OLD`.

    ``labels`` has ``stamp_ns`` (sorted) and ``class_index``; scans may come in any order.
    """
    return classes_of(match_rows(scan_stamps, labels, rule), labels)


def drop_counts(cls: npt.NDArray[np.int64], kind: MatchKind) -> dict[str, int]:
    """Scans left without a label, per reason of ``kind``."""
    if kind == "nearest":
        return {DROP_NO_LABEL: int((cls < 0).sum())}
    return {
        DROP_BEFORE_FIRST: int((cls == NO_LABEL).sum()),
        DROP_TOO_OLD: int((cls == TOO_OLD).sum()),
    }


@dataclass(frozen=True)
class Gaps:
    """Timing of a label topic against the scans."""

    median_s: float | None  # median gap between consecutive label messages
    longest_s: float | None
    scan_period_s: float | None  # median gap between consecutive scans

    def as_dict(self) -> dict[str, float | None]:
        return {
            "label_median_gap_s": self.median_s,
            "label_longest_gap_s": self.longest_s,
            "scan_period_s": self.scan_period_s,
        }


def gap_stats(stamps: npt.NDArray[np.int64]) -> tuple[float | None, float | None]:
    """(median, longest) gap in seconds between consecutive stamps; ``None`` under two stamps."""
    if len(stamps) < 2:
        return None, None
    d = np.diff(np.sort(np.asarray(stamps, dtype=np.int64)))
    median_ns = float(np.median(d.astype(np.float64)))
    return round(median_ns / 1e9, 4), round(float(d.max()) / 1e9, 4)


def gaps(label_stamps: npt.NDArray[np.int64], scan_stamps: npt.NDArray[np.int64]) -> Gaps:
    median, longest = gap_stats(label_stamps)
    period, _ = gap_stats(scan_stamps)
    return Gaps(median, longest, period)


SPARSE_MEDIAN_FACTOR = 2.0  # label median gap > this × the scan period: sparse labels
SILENCE_S = 1.0  # a label gap at least this long (and ≥ 5 scan periods) is a silence
SILENCE_SCAN_PERIODS = 5.0


def is_sparse(g: Gaps) -> bool:
    """Labels much sparser than the scans, or with long silences."""
    if g.median_s is None or g.longest_s is None or not g.scan_period_s:
        return False
    if g.median_s > SPARSE_MEDIAN_FACTOR * g.scan_period_s:
        return True
    return g.longest_s >= max(SILENCE_S, SILENCE_SCAN_PERIODS * g.scan_period_s)


def alternative(rule: MatchRule) -> MatchRule:
    """The other rule, with the same tolerance and max-age (for the comparison in the report)."""
    kind: MatchKind = "last" if rule.kind == "nearest" else "nearest"
    return MatchRule(kind, rule.tolerance_s, rule.max_age_s)


def _seconds(x: float) -> str:
    return f"{x:.3g} s"


def hint(topic: str, label_kind: str, rule: MatchRule, g: Gaps, unlabelled: int) -> str | None:
    """One line suggesting the other rule when the label topic is much sparser than the scans."""
    if rule.kind != "nearest" or unlabelled == 0 or not is_sparse(g):
        return None
    assert g.median_s is not None and g.longest_s is not None and g.scan_period_s is not None
    timing = (
        f"{topic} has gaps of {_seconds(g.median_s)} (median) up to {_seconds(g.longest_s)}, "
        f"scans come every {_seconds(g.scan_period_s)}"
    )
    if label_kind == "odom":
        half = math.ceil(g.longest_s / 2 * 100) / 100
        return (
            f"hint: {timing}; odometry is measured, not held: --tolerance {half:g} (half the "
            "longest gap) reaches across every gap; --match last is for commands"
        )
    return (
        f"hint: {timing}; if it holds each command until the next one (keyboard teleop, a "
        "joystick without autorepeat), use --match last"
    )


def combined_gaps(per_bag: list[Gaps]) -> Gaps:
    """Several bags as one: median of the medians and periods, longest of the longest gaps."""
    med = [g.median_s for g in per_bag if g.median_s is not None]
    lon = [g.longest_s for g in per_bag if g.longest_s is not None]
    per = [g.scan_period_s for g in per_bag if g.scan_period_s is not None]
    return Gaps(
        float(np.median(med)) if med else None,
        max(lon) if lon else None,
        float(np.median(per)) if per else None,
    )


def matching_report(
    rule: MatchRule,
    labelled: dict[MatchKind, int],
    dropped: dict[MatchKind, dict[str, int]],
    per_bag: list[tuple[str, Gaps]],
    topic: str,
    label_kind: str,
) -> dict[str, Any]:
    """``report.json``'s ``matching``: the rule, what each rule labels, timing, a hint."""
    g = combined_gaps([x for _, x in per_bag])
    other = alternative(rule).kind
    return {
        "rule": rule.kind,
        "description": rule.describe(),
        "tolerance_s": rule.tolerance_s,
        "max_age_s": None if math.isinf(rule.max_age_s) else rule.max_age_s,
        "per_rule": {
            k: {"labelled": labelled[k], "dropped": dropped[k]} for k in (rule.kind, other)
        },
        "label_topic": topic,
        "timing": [{"bag": name, **x.as_dict()} for name, x in per_bag],
        "hint": hint(topic, label_kind, rule, g, sum(dropped[rule.kind].values())),
    }
