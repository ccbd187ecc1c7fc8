"""A forward model of the laser: predict the next scan, and ride through a short dropout.

A forward model maps the current preprocessed scan (canonical grid, metres, invalid returns at
``range_max``: "nothing seen") and the command about to be executed for one scan period to the
next scan. Three predictors share one interface (:class:`ForwardModel`):

- :class:`CopyForward` (kind ``forward_copy``): the next scan is the current one;
- :class:`RigidForward` (kind ``forward_rigid``): the current scan moved by the commanded
  motion over one period (:func:`rigid_predict`, pure geometry, no training);
- :class:`OnnxForward` (kind ``forward_esn``): the learned reservoir model that
  :mod:`training.forward_model` fits and exports, one step per ``session.run`` with the
  reservoir state as input and output.

A forward model's directory holds a ``model.json`` with one of :data:`FORWARD_KINDS`; the
policy loader refuses those kinds (:func:`aisra.artifact.ModelMeta.from_dict`), and
:func:`load_forward` refuses a policy's.

:class:`RideThrough` is the node's ride-through, free of ROS: after one scan period without a
scan it feeds the predicted scan to the :class:`~aisra.control.Controller` (source
``predicted``, the policy's command scaled by ``speed_scale`` before the safety monitor, which
acts on the predicted ranges), until a real scan arrives (the first real scan ends it) or
``horizon`` seconds on predicted scans are used up; then it asks for a stop.
Runtime imports: numpy, onnxruntime (for ``forward_esn`` only) and ``aisra``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import numpy.typing as npt

from aisra.artifact import FORWARD_MODEL_KINDS, MODEL_JSON, MODEL_ONNX, sha256_file
from aisra.atomic import write_json
from aisra.errors import AisraError, ModelError
from aisra.scan import TWO_PI, ScanGeometry, canonical_angles
from aisra.settings import check_value

if TYPE_CHECKING:
    from aisra.control import Controller, Decision

FloatArray = npt.NDArray[np.float64]
F32 = npt.NDArray[np.float32]

FORWARD_SCHEMA_VERSION = 1
FORWARD_COPY = "forward_copy"
FORWARD_RIGID = "forward_rigid"
FORWARD_ESN = "forward_esn"
FORWARD_KINDS: tuple[str, ...] = FORWARD_MODEL_KINDS
assert FORWARD_KINDS == (FORWARD_COPY, FORWARD_RIGID, FORWARD_ESN)
# ONNX names of a forward_esn step graph.
RANGES_IN = "ranges"
BASE_IN = "base"  # the prediction the reservoir's readout corrects (copy or rigid), [1, beams]
COMMAND_IN = "command"
STATE_IN = "state"
NEXT_OUT = "next_ranges"
STATE_OUT = "state_out"
# Predicted ranges are kept at least this far (m): a preprocessed range below the geometry's
# range_min would count as an invalid return, i.e. as "nothing seen".
MIN_PREDICTED_RANGE = 0.01


# -- the geometric baseline ---------------------------------------------------------------


def motion_over(linear: FloatArray, angular: FloatArray, period: float) -> tuple[FloatArray, ...]:
    """``(dx, dy, dθ)`` of exact unicycle motion over ``period`` at constant velocities."""
    th = angular * period
    small = np.abs(angular) < 1e-9
    w = np.where(small, 1.0, angular)
    dx = np.where(small, linear * period, linear / w * np.sin(th))
    dy = np.where(small, 0.0, linear / w * (1.0 - np.cos(th)))
    return dx, dy, th


def rigid_predict(
    ranges: npt.ArrayLike,
    linear: npt.ArrayLike,
    angular: npt.ArrayLike,
    period: float,
    range_max: float,
) -> FloatArray:
    """The scan seen after the robot moves at ``(linear, angular)`` for ``period`` seconds.

    ``ranges`` ``(B,)`` or ``(N, B)`` on the canonical grid (beam ``i`` at ``i·2π/B``), hits
    below ``range_max``. Each hit becomes a point; neighbouring hits at similar ranges are joined
    into segments (a surface), all moved into the new robot frame, and each canonical ray takes
    its nearest intersection with a segment. So a planar wall is predicted exactly. A hit not on
    any segment is binned by its new bearing; beams that see nothing moved keep their current
    range (revealed space is not guessed). Results are clipped to ``[MIN_PREDICTED_RANGE,
    range_max]``.
    """
    r = np.asarray(ranges, dtype=np.float64)
    one = r.ndim == 1
    r = np.atleast_2d(r)
    n, b = r.shape
    v = np.broadcast_to(np.asarray(linear, dtype=np.float64), (n,))
    w = np.broadcast_to(np.asarray(angular, dtype=np.float64), (n,))
    step = TWO_PI / b
    theta = canonical_angles(b)
    hit = (r > 0.0) & (r < range_max - 1e-6)
    dx, dy, dth = motion_over(v, w, period)
    c, s = np.cos(dth)[:, None], np.sin(dth)[:, None]
    px = r * np.cos(theta) - dx[:, None]
    py = r * np.sin(theta) - dy[:, None]
    qx = c * px + s * py
    qy = -s * px + c * py
    out = np.full(n * b, np.inf)
    rows = (np.arange(n) * b)[:, None]
    # segments between beam j and j+1 (wrapping round)
    r1 = np.roll(r, -1, axis=1)
    joined = hit & np.roll(hit, -1, axis=1)
    joined &= np.abs(r - r1) <= 0.05 + 0.2 * np.minimum(r, r1)
    ax, ay = qx, qy
    bx, by = np.roll(qx, -1, axis=1), np.roll(qy, -1, axis=1)
    ba = np.arctan2(ay, ax)
    span = np.mod(np.arctan2(by, bx) - ba + math.pi, TWO_PI) - math.pi
    lo = np.where(span >= 0, ba, ba + span)
    width = np.abs(span)
    joined &= width < math.pi / 2
    first = np.ceil(lo / step - 1e-9)
    count = np.where(joined, np.floor((lo + width) / step + 1e-9) - first + 1, 0).astype(np.int64)
    ex, ey = bx - ax, by - ay
    cross_a = ax * ey - ay * ex
    for k in range(int(count.max(initial=0))):
        sel = count > k
        phi = (first + k) * step
        ux, uy = np.cos(phi), np.sin(phi)
        denom = ux * ey - uy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = cross_a / denom
        ok = sel & (np.abs(denom) > 1e-12) & (t > 0)
        beam = np.mod((first + k).astype(np.int64), b)
        np.minimum.at(out, (rows + beam)[ok], t[ok])
    part = joined | np.roll(joined, 1, axis=1)  # a hit that starts or ends a segment
    lone = hit & ~part
    if lone.any():
        near = np.mod(np.rint(np.arctan2(qy, qx) / step).astype(np.int64), b)
        np.minimum.at(out, (rows + near)[lone], np.hypot(qx, qy)[lone])
    res = out.reshape(n, b)
    res = np.where(np.isfinite(res), res, r)
    np.clip(res, MIN_PREDICTED_RANGE, range_max, out=res)
    return res[0] if one else res


# -- predictors ---------------------------------------------------------------------------


class ForwardModel(Protocol):
    """One scan period ahead: ``step(ranges, linear, angular)`` → the next scan (B,)."""

    kind: str
    beams: int
    period: float
    range_max: float

    def reset(self) -> None: ...

    def step(self, ranges: npt.ArrayLike, linear: float, angular: float) -> F32: ...


@dataclass
class CopyForward:
    """The next scan equals the current one."""

    beams: int = 360
    period: float = 0.2
    range_max: float = 3.5
    kind: str = FORWARD_COPY

    def reset(self) -> None:
        pass

    def step(self, ranges: npt.ArrayLike, linear: float, angular: float) -> F32:
        return np.clip(np.asarray(ranges, dtype=np.float32), MIN_PREDICTED_RANGE, self.range_max)


@dataclass
class RigidForward:
    """The current scan moved by the commanded motion over one period (:func:`rigid_predict`)."""

    beams: int = 360
    period: float = 0.2
    range_max: float = 3.5
    kind: str = FORWARD_RIGID

    def reset(self) -> None:
        pass

    def step(self, ranges: npt.ArrayLike, linear: float, angular: float) -> F32:
        out = rigid_predict(ranges, linear, angular, self.period, self.range_max)
        return out.astype(np.float32)


class OnnxForward:
    """A ``forward_esn`` directory: ``model.onnx`` (one step, state in and out) + ``model.json``."""

    kind = FORWARD_ESN

    def __init__(self, model_dir: Path | str, meta: dict[str, Any]) -> None:
        import onnxruntime as ort

        path = Path(model_dir) / MODEL_ONNX
        if not path.is_file():
            raise ModelError("no model.onnx here", path)
        if sha256_file(path) != meta.get("onnx_sha256"):
            raise ModelError("SHA-256 does not match model.json's onnx_sha256", path)
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        self.beams = int(meta["beams"])
        self.period = float(meta["period"])
        self.range_max = float(meta["range_max"])
        self.base = str(meta.get("base", "copy"))
        if self.base not in ("copy", "rigid"):
            raise ModelError(f"forward model base must be copy or rigid, got {self.base!r}", path)
        shape = meta["state"]["shape"]
        self.state_shape = tuple(int(d) for d in shape)
        self.state = np.zeros(self.state_shape, dtype=np.float32)

    def reset(self) -> None:
        self.state = np.zeros(self.state_shape, dtype=np.float32)

    def step(self, ranges: npt.ArrayLike, linear: float, angular: float) -> F32:
        row = np.asarray(ranges, dtype=np.float32).reshape(1, self.beams)
        cmd = np.array([[linear, angular]], dtype=np.float32)
        base = (
            rigid_predict(row, linear, angular, self.period, self.range_max).astype(np.float32)
            if self.base == "rigid"
            else row
        )
        feed = {RANGES_IN: row, BASE_IN: base, COMMAND_IN: cmd, STATE_IN: self.state}
        nxt, new = self.session.run([NEXT_OUT, STATE_OUT], feed)
        if np.isfinite(new).all():
            self.state = new
        out: F32 = np.clip(
            np.nan_to_num(nxt[0], nan=MIN_PREDICTED_RANGE), MIN_PREDICTED_RANGE, self.range_max
        )
        return out


def read_forward_meta(model_dir: Path | str) -> dict[str, Any]:
    """``model.json`` of a forward model, checked; :class:`ModelError` for anything else."""
    path = Path(model_dir) / MODEL_JSON
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ModelError("no model.json here", path) from None
    except (OSError, json.JSONDecodeError) as e:
        raise ModelError(f"cannot read: {e}", path) from None
    if not isinstance(meta, dict) or meta.get("kind") not in FORWARD_KINDS:
        kind = meta.get("kind", "mlp") if isinstance(meta, dict) else None
        raise ModelError(
            f"model kind {kind!r} is not a forward model of the laser ({', '.join(FORWARD_KINDS)})"
            "; a policy goes in model_dir",
            path,
        )
    if meta.get("schema_version") != FORWARD_SCHEMA_VERSION:
        raise ModelError(f"forward schema_version must be {FORWARD_SCHEMA_VERSION}", path)
    for key in ("beams", "period", "range_max"):
        value = meta.get(key)
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ModelError(f"forward model {key} must be a positive number, got {value!r}", path)
    if meta["kind"] == FORWARD_ESN and not isinstance(meta.get("state"), dict):
        raise ModelError("a forward_esn model needs a state", path)
    return meta


def load_forward(model_dir: Path | str) -> ForwardModel:
    """The predictor a forward model directory describes."""
    meta = read_forward_meta(model_dir)
    args = (int(meta["beams"]), float(meta["period"]), float(meta["range_max"]))
    if meta["kind"] == FORWARD_COPY:
        return CopyForward(*args)
    if meta["kind"] == FORWARD_RIGID:
        return RigidForward(*args)
    return OnnxForward(model_dir, meta)


def write_baseline_dir(
    model_dir: Path | str, kind: str, beams: int, period: float, range_max: float
) -> Path:
    """A model directory for a predictor without weights (``forward_copy``/``forward_rigid``)."""
    if kind not in (FORWARD_COPY, FORWARD_RIGID):
        raise AisraError(f"{kind!r} is not a baseline predictor")
    out = Path(model_dir)
    out.mkdir(parents=True, exist_ok=True)
    meta = {
        "schema_version": FORWARD_SCHEMA_VERSION,
        "kind": kind,
        "beams": beams,
        "period": period,
        "range_max": range_max,
        "what": "a forward model of the laser (next scan from scan + command); not a policy",
    }
    write_json(out / MODEL_JSON, meta)
    return out


# -- riding through a dropout -------------------------------------------------------------


def canonical_geometry(beams: int, range_max: float) -> ScanGeometry:
    """The geometry of a predicted scan: the canonical grid in the base frame."""
    return ScanGeometry(0.0, TWO_PI / beams, beams, MIN_PREDICTED_RANGE / 2, range_max)


@dataclass(frozen=True)
class RideConfig:
    """``horizon``: s on predicted scans at most (hard bound); ``speed_scale`` on both
    velocities; ``margin``: s, how late the caller's clock ticks may be (stops that much early)."""

    horizon: float = 1.0
    speed_scale: float = 0.5
    margin: float = 0.0

    def validate(self) -> None:
        check_value("ride_through_horizon", self.horizon)
        check_value("ride_through_speed_scale", self.speed_scale)


STOP = "stop"


class RideThrough:
    """Blind driving on predicted scans between the last real scan and the horizon.

    Call :meth:`on_real` after every real scan's decision (with the scan preprocessed for the
    forward model and the command sent) and :meth:`tick` often (the node: every
    ``period / 10``). ``tick`` returns None (nothing to do), a :class:`Decision` on a predicted
    scan to publish, or :data:`STOP` once, when the horizon is used up (the caller stops as its
    watchdog does). A command on a predicted scan is only issued when it ends within the horizon
    (``now − start + period + margin ≤ horizon``).
    """

    def __init__(self, model: ForwardModel, controller: Controller, config: RideConfig) -> None:
        config.validate()
        self.model = model
        self.controller = controller
        self.config = config
        self.period = float(model.period)
        self.geometry = canonical_geometry(model.beams, model.range_max)
        self.dropouts = 0
        self.ride_steps = 0
        self.ride_time = 0.0
        self.last_real: float | None = None
        self.ride_start: float | None = None
        self.steps = 0  # predicted steps in this dropout
        self.done = False  # this dropout's horizon is used up (stopped)
        self._next: F32 | None = None
        self.last_predicted: F32 | None = None  # the last predicted scan driven on

    @property
    def riding(self) -> bool:
        """Whether it drives on predicted scans now."""
        return self.ride_start is not None and not self.done

    def holds_watchdog(self, now: float) -> bool:
        """Whether the watchdog should leave the robot to the ride-through now."""
        if self.last_real is None or self.done or self._next is None:
            return False
        # a clock that went back (a simulator restarted, a bag looped) holds nothing
        return 0.0 <= now - self.last_real < self.period + self.config.horizon

    def on_real(self, ranges: npt.ArrayLike, linear: float, angular: float, now: float) -> None:
        """A real scan arrived (it wins: the ride-through ends); ``(linear, angular)`` was sent."""
        if self.ride_start is not None and not self.done:
            self.ride_time += now - self.ride_start
        self.ride_start = None
        self.done = False
        self.steps = 0
        self.last_real = now
        self._next = self.model.step(ranges, linear, angular)

    def reset(self) -> None:
        """Forget the last real scan (disengaged, the watchdog stopped, a frame error)."""
        self.model.reset()
        self._next = None
        self.last_real = None
        self.ride_start = None

    def tick(self, now: float) -> Decision | str | None:
        if self.last_real is None or self.done or self._next is None:
            return None
        due = self.last_real + self.period * (self.steps + 1) - 1e-9
        h, margin = self.config.horizon, self.config.margin
        start = self.ride_start
        if start is not None and now - start + margin >= h - 1e-9:
            return self._stop(now)
        if now < due:
            return None
        if self.ride_start is None:
            self.ride_start = now
            self.dropouts += 1
        if now - self.ride_start + self.period + margin > h + 1e-9:
            return self._stop(now)  # the next step would end beyond the horizon
        pred = self._next
        from aisra.control import PREDICTED  # (aisra.control imports this module)

        d = self.controller.step(
            pred, self.geometry, source=PREDICTED, scale=self.config.speed_scale
        )
        self.last_predicted = pred
        self._next = self.model.step(pred, d.linear, d.angular)
        self.steps += 1
        self.ride_steps += 1
        return d

    def _stop(self, now: float) -> str:
        self.done = True
        assert self.ride_start is not None
        self.ride_time += now - self.ride_start
        self.controller.stop()
        return STOP

    def ride_seconds(self, now: float) -> float:
        """Blind time so far, the current dropout included."""
        start = self.ride_start
        extra = now - start if start is not None and not self.done else 0.0
        return self.ride_time + max(0.0, extra)


__all__ = [
    "FORWARD_KINDS",
    "STOP",
    "CopyForward",
    "ForwardModel",
    "OnnxForward",
    "RideConfig",
    "RideThrough",
    "RigidForward",
    "canonical_geometry",
    "load_forward",
    "motion_over",
    "read_forward_meta",
    "rigid_predict",
    "write_baseline_dir",
]
