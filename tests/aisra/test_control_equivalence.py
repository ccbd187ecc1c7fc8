"""Controller.step makes the same decisions as before it was made fast (issue 23 item 5).

``tests/fixtures/controller_sequence.npz`` holds 200 scans of simulated drives (100 of a
sim-trained model driving through the Controller in a cluttered world with two walkers,
``gen:clutter:hard:1``, then 100 of a driver that weaves forward into whatever is there in the
same world; windows of scans round the close encounters; the LDS-01 laser model) in
centimetres (0: no return), and the decisions the Controller of commit
3019b8c (before the perception, the clearance memory and the sweep were restructured) made on
them, open loop, with the committed fixture model (``tests/fixtures/sector_model``) under each
of :data:`VARIANTS`. A few scans are spoilt on replay (:func:`spoil`: NaN, inf and negative
returns, an all-invalid scan) so the unusable path and the validity mask are exercised too.

Every figure of every decision must be the same to the bit: the stages changed how they compute,
not what. Re-record (``python tests/aisra/test_control_equivalence.py``) only after a change
that is meant to change decisions, and say so. Re-recorded once since: the stop zone turns a
command that does not turn away, with the sweep on (issue 23); only the angular velocity of
stop-zone scans changed, and what follows from it (the turn hold, ``low_confidence: last``);
and ``approach_time`` 1 s by default: forward commands into the walkers' paths became clearance
stops. Again for the recovery (``recovery_scans`` 40 by default, :mod:`aisra.recovery`): in the
default variant the scans after 40 without way made became its turns and drives; and for
``clearance_half_width`` 0.14 m by default (was 0.125 m).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from aisra.control import Controller
from aisra.policy import OnnxPolicy
from aisra.scan import ScanGeometry
from aisra.settings import Settings

FIXTURE = Path(__file__).parent.parent / "fixtures" / "controller_sequence.npz"
MODEL = Path(__file__).parent.parent / "fixtures" / "sector_model"
LDS01 = ScanGeometry(0.0, 2.0 * math.pi / 360, 360, 0.12, 3.5)
# The laser 0.08 m behind the base origin, its scan in the base frame (the has_origin path).
OFFSET = ScanGeometry(0.0, 2.0 * math.pi / 360, 360, 0.12, 3.5, origin_x=-0.08)
# A laser that sees only the front half (no rear sector at all): beams 270°…359°, 0°…90°.
FRONT_HALF = ScanGeometry(-math.pi / 2, 2.0 * math.pi / 360, 181, 0.12, 3.5)
HALF_BEAMS = np.r_[270:360, 0:91]
# name: (settings that differ from the defaults, geometry, with stamps, with commands)
VARIANTS: dict[str, tuple[dict[str, Any], ScanGeometry, bool, bool]] = {
    "defaults": ({}, LDS01, False, False),
    "stamped": ({}, LDS01, True, False),
    "no_memory_no_turn": ({"clearance_memory": 0.0, "clearance_turn": 0.0}, LDS01, False, False),
    "long_sweep": (
        {"clearance_distance": 0.4, "clearance_half_width": 0.2, "clearance_memory": 1.0},
        LDS01,
        True,
        False,
    ),
    "filters": (
        {
            "front_blind": "slow",
            "front_blind_scans": 2,
            "front_blind_share": 0.5,
            "min_confidence": 0.5,
            "low_confidence": "last",
            "smoothing": 3,
            "turn_hold": 3,
            "rear_stop_distance": 0.5,
            "stop_distance": 0.35,
        },
        LDS01,
        False,
        False,
    ),
    "no_rear_narrow": (
        {"rear_stop_distance": 0.0, "stop_half_angle": 0.0, "front_blind": "stop"},
        LDS01,
        False,
        False,
    ),
    "turns": (
        {
            "velocities": {
                "forward_left": (0.0, 1.0),
                "forward_right": (0.0, -1.0),
                "left": (0.0, 1.5),
                "right": (0.0, -1.5),
            }
        },
        LDS01,
        False,
        False,
    ),
    "offset": ({"rear_stop_distance": 0.3}, OFFSET, True, False),
    "teleop": ({"clearance_memory": 0.6}, LDS01, True, True),
    "front_half": ({}, FRONT_HALF, True, False),
}
FIELDS = ("linear", "angular", "class_index", "reason", "nearest_front", "source")


def spoil(i: int, r: npt.NDArray[np.float32], geometry: ScanGeometry) -> npt.NDArray[np.float32]:
    """Scan ``i`` as replayed: some with NaN, inf or negative returns, one with none valid.
    (No NaN with a mounting offset: the reprojecting preprocessing raises IndexError on one,
    aisra/scan.py's business, reported.)"""
    r = r.copy()
    if i % 37 == 5 and not geometry.has_origin:
        r[::7] = np.nan
    if i % 41 == 9:
        r[340:] = np.inf
        r[:12] = -1.0
    if i == 150:
        r[:] = 0.0
    return r


def stamps(n: int) -> list[float | None]:
    """5 Hz with jitter, a repeated stamp, a jump, a missing stamp (a predicted scan)."""
    rng = np.random.default_rng(3)
    t = np.cumsum(0.2 + rng.uniform(-0.02, 0.02, n))
    t[100:] += 3.0  # a jump longer than any memory
    out: list[float | None] = [float(x) for x in t]
    out[60] = out[59]
    out[130] = None
    return out


def command(i: int) -> tuple[float, float] | None:
    """A person drives now and then (forward, curving, backing, too fast)."""
    if i % 10 < 6:
        return None
    return [(0.2, 0.0), (0.15, 1.2), (-0.1, 0.0), (0.5, -3.5)][i % 4]


def replay(
    controller_class: type, policy: OnnxPolicy, scans: npt.NDArray[np.float32], variant: str
) -> dict[str, npt.NDArray[Any]]:
    """Every decision of one variant, field by field."""
    values, geometry, stamped, commanded = VARIANTS[variant]
    plain = {k: v for k, v in values.items() if k != "velocities"}
    settings = replace(Settings().with_values(plain), velocities=values.get("velocities", {}))
    c = controller_class(policy, settings)
    times = stamps(len(scans))
    out: dict[str, list[Any]] = {f: [] for f in (*FIELDS, "probabilities")}
    for i, raw in enumerate(scans):
        if i == 170:
            c.stop()  # the watchdog: memory and filters start afresh
        if geometry.count != raw.size:
            raw = raw[HALF_BEAMS]
        d = c.step(
            spoil(i, raw, geometry),
            geometry,
            times[i] if stamped else None,
            command=command(i) if commanded else None,
            scale=0.5 if commanded and i % 10 == 5 else 1.0,
        )
        for f in FIELDS:
            out[f].append(getattr(d, f))
        probs = np.full(len(policy.classes), np.nan, dtype=np.float32)
        probs[: d.probabilities.size] = d.probabilities
        out["probabilities"].append(probs)
    return {k: np.asarray(v) for k, v in out.items()}


@pytest.fixture(scope="module")
def recorded() -> dict[str, npt.NDArray[Any]]:
    with np.load(FIXTURE) as f:
        return dict(f)


@pytest.fixture(scope="module")
def fixture_policy() -> OnnxPolicy:
    return OnnxPolicy(MODEL, intra_op_threads=1)


def scans_of(recorded: dict[str, npt.NDArray[Any]]) -> npt.NDArray[np.float32]:
    return (recorded["scans_cm"].astype(np.float32) / np.float32(100.0)).astype(np.float32)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_the_same_decisions_as_before(
    variant: str, recorded: dict[str, npt.NDArray[Any]], fixture_policy: OnnxPolicy
) -> None:
    now = replay(Controller, fixture_policy, scans_of(recorded), variant)
    for f in (*FIELDS, "probabilities"):
        before = recorded[f"{variant}.{f}"]
        same = (before == now[f]) | (before != before) & (now[f] != now[f])  # NaN = NaN
        bad = np.flatnonzero(~same.reshape(len(before), -1).all(axis=1))
        assert not bad.size, f"{variant}: {f} differs at scans {bad[:10].tolist()}"


def test_the_sequence_exercises_every_stage(recorded: dict[str, npt.NDArray[Any]]) -> None:
    """The recorded decisions are not a trivial sequence: each safety stage acts in some
    variant, and so do the behaviour filters and the unusable path."""
    reasons = {r for k, v in recorded.items() if k.endswith(".reason") for r in v.tolist()}
    wanted = {"clearance", "stop_zone", "rear_check", "front_blind", "clamp", "unusable_scan"}
    wanted |= {"turn_hold", "low_confidence"}
    assert wanted <= reasons, wanted - reasons
    defaults = recorded["defaults.reason"].tolist()
    assert defaults.count("clearance") >= 3 and defaults.count("") >= 50


def record(
    controller_class: type = Controller, scans: npt.NDArray[np.uint16] | None = None
) -> None:
    """Write the fixture: ``scans`` (cm; default: the fixture's own) and every variant's
    decisions with ``controller_class``."""
    if scans is None:
        with np.load(FIXTURE) as f:
            scans = f["scans_cm"]
    policy = OnnxPolicy(MODEL, intra_op_threads=1)
    r = (scans.astype(np.float32) / np.float32(100.0)).astype(np.float32)
    out: dict[str, npt.NDArray[Any]] = {"scans_cm": scans}
    for variant in VARIANTS:
        for k, v in replay(controller_class, policy, r, variant).items():
            out[f"{variant}.{k}"] = v
    np.savez_compressed(FIXTURE, **out)  # type: ignore[arg-type]


if __name__ == "__main__":
    record()
