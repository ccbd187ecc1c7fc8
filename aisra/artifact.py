"""The model artifact: ``model.onnx`` beside ``model.json``, and how to check one before driving.

``model.onnx`` takes float32 ``[batch, beams]`` ranges in metres, already through
:func:`aisra.scan.preprocess_scan` with the artifact's ``beams`` and ``invalid_value``; the
min-max scaling is inside the graph. It outputs class probabilities ``[batch, classes]``.

``model.json`` holds everything else, as plain JSON (schema version :data:`SCHEMA_VERSION`).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from aisra.atomic import Staging, write_json
from aisra.errors import ModelError, ScanError
from aisra.labels import CLASS_NAMES
from aisra.scan import InvalidValue, ScanGeometry, check_invalid_value

SCHEMA_VERSION = 1
MODEL_ONNX = "model.onnx"
MODEL_JSON = "model.json"
ANGLE_CONVENTION = "beam i at i*360/beams degrees, 0 ahead, counter-clockwise (REP 103)"


@dataclass
class ModelMeta:
    """The contents of ``model.json``."""

    classes: list[str]
    beams: int
    invalid_value: InvalidValue
    scaler: dict[str, Any]
    velocities: dict[str, list[float]]
    onnx_sha256: str
    schema_version: int = SCHEMA_VERSION
    angle_convention: str = ANGLE_CONVENTION
    training: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    dataset_sha256: str | None = None
    versions: dict[str, str] = field(default_factory=dict)
    created: str | None = None
    # The model's kind (MODEL_KINDS; absent in older files: "mlp") and, for a model with
    # memory, its state: see STATE_FIELDS and aisra.policy.
    kind: str = "mlp"
    state: dict[str, Any] | None = None
    # The laser most training scans came from (TrainingLaser; absent in older files).
    laser: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        # Put the fields a reader looks for first.
        order = ["schema_version", "kind", "classes", "beams", "angle_convention", "invalid_value"]
        if d["state"] is None:  # a memoryless model has no state to describe
            del d["state"]
        if d["laser"] is None:
            del d["laser"]
        return {k: d[k] for k in order} | {k: v for k, v in d.items() if k not in order}

    @classmethod
    def from_dict(cls, d: dict[str, Any], path: Path | str = MODEL_JSON) -> ModelMeta:
        if not isinstance(d, dict):
            raise ModelError("model.json does not hold a JSON object", path)
        version = d.get("schema_version")
        if version != SCHEMA_VERSION:
            raise ModelError(
                f"schema_version is {version!r}, this AISRA reads version {SCHEMA_VERSION}", path
            )
        if d.get("kind") in FORWARD_MODEL_KINDS:
            raise ModelError(
                f"this is a forward model of the laser (kind {d['kind']!r}), not a policy (the "
                "studies run it: python -m studies.laser_outages --forward-model-dir)",
                path,
            )
        known = set(cls.__dataclass_fields__)
        missing = [
            k
            for k in ("classes", "beams", "invalid_value", "scaler", "velocities", "onnx_sha256")
            if k not in d
        ]
        if missing:
            raise ModelError(f"missing field(s) {', '.join(missing)}", path)
        meta = cls(**{k: v for k, v in d.items() if k in known})
        meta.validate(path)
        return meta

    def validate(self, path: Path | str = MODEL_JSON) -> None:
        check_kind(self.kind, self.state, path)
        if self.laser is not None:
            TrainingLaser.from_meta(self.laser, path)
        if not self.classes or any(c not in CLASS_NAMES for c in self.classes):
            raise ModelError(f"classes {self.classes!r} are not drive classes", path)
        if len(set(self.classes)) != len(self.classes):
            raise ModelError(f"classes {self.classes!r} repeat a name", path)
        if not isinstance(self.beams, int) or self.beams <= 0:
            raise ModelError(f"beams must be a positive integer, got {self.beams!r}", path)
        try:
            check_invalid_value(self.invalid_value)
        except ScanError as e:
            raise ModelError(e.message, path) from None
        for name in self.classes:
            v = self.velocities.get(name)
            if (
                not isinstance(v, list | tuple)
                or len(v) != 2
                or not all(isinstance(x, int | float) and math.isfinite(x) for x in v)
            ):
                raise ModelError(f"velocity for class {name!r} must be [linear, angular]", path)


@dataclass(frozen=True)
class TrainingLaser:
    """The laser a model was trained on (``model.json``'s ``laser``), and how another maps on.

    A robot's laser that reaches further than the training laser is read as the training laser
    would have seen the world (:meth:`onto`): returns beyond its ``range_max`` become no-returns,
    as they were in every training scan. What cannot be mapped (a shorter reach, another field
    of view or beam count) is said by :meth:`mismatches`.
    """

    beams: int
    field_of_view_deg: float
    range_min: float
    range_max: float

    # Differences below these are the same laser (rounding, firmware revisions).
    FOV_TOLERANCE_DEG = 1.0
    RANGE_TOLERANCE = 0.05  # relative

    @classmethod
    def from_meta(cls, d: Any, path: Path | str = MODEL_JSON) -> TrainingLaser:
        keys = ("beams", "field_of_view_deg", "range_min", "range_max")
        if not isinstance(d, dict) or any(k not in d for k in keys):
            raise ModelError(f"laser must give {', '.join(keys)}", path)
        beams, fov, lo, hi = (d[k] for k in keys)
        numbers = (fov, lo, hi)
        if (
            isinstance(beams, bool)
            or not isinstance(beams, int)
            or beams <= 0
            or not all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                for v in numbers
            )
            or not 0 < fov <= 360.0
            or not hi > 0
            or lo > hi
        ):
            raise ModelError(f"laser {d!r} is not a laser geometry", path)
        return cls(beams, float(fov), float(lo), float(hi))

    def onto(self, geometry: ScanGeometry) -> ScanGeometry:
        """``geometry`` with its reach cut to the training laser's: the same object when it does
        not reach further."""
        if geometry.range_max <= self.range_max:
            return geometry
        return replace(geometry, range_max=max(self.range_max, geometry.range_min))

    def mismatches(self, geometry: ScanGeometry) -> list[str]:
        """What differs between a scan's raw geometry (before any mounting) and this laser, in
        words for a warning; [] when they match."""
        out = []
        fov = math.degrees(geometry.field_of_view)
        if abs(fov - self.field_of_view_deg) > self.FOV_TOLERANCE_DEG:
            out.append(
                f"field of view {fov:.4g}° where the model was trained on "
                f"{self.field_of_view_deg:.4g}°"
                + (
                    ": the beams this laser does not cover read as no-return"
                    if fov < self.field_of_view_deg
                    else ""
                )
            )
        if geometry.count != self.beams:
            out.append(
                f"{geometry.count} beams where the model was trained on {self.beams} "
                "(resampled onto the model's grid)"
            )
        rel = abs(geometry.range_max - self.range_max) / self.range_max
        if rel > self.RANGE_TOLERANCE:
            if geometry.range_max > self.range_max:
                out.append(
                    f"range_max {geometry.range_max:g} m where the model was trained on "
                    f"{self.range_max:g} m: returns beyond {self.range_max:g} m are read as "
                    "no-return, as the training laser saw them"
                )
            else:
                out.append(
                    f"range_max {geometry.range_max:g} m where the model was trained on "
                    f"{self.range_max:g} m: it never saw a laser this short; retrain on this laser"
                )
        return out


# The model kinds this AISRA can drive. A stateful kind's model.onnx takes ``ranges [1, beams]``
# and its state, and returns the probabilities and the new state (see aisra.policy).
MODEL_KINDS: tuple[str, ...] = ("mlp", "history", "esn")
STATEFUL_KINDS: tuple[str, ...] = ("history", "esn")
# The kinds of a forward model of the laser (aisra.forward, studies.forward_model): model.json
# files a policy loader refuses by name.
FORWARD_MODEL_KINDS: tuple[str, ...] = ("forward_copy", "forward_rigid", "forward_esn")
# model.json "state": the graph's state input/output names, the state's shape, how it starts
# ("zeros"; "repeat_scan": the first scan after a reset, repeated) and the stamp gap in seconds
# beyond which the state is reset.
STATE_FIELDS = ("input", "output", "shape", "init", "reset_gap")
STATE_INITS = ("zeros", "repeat_scan")


def check_kind(kind: Any, state: Any, path: Path | str = MODEL_JSON) -> None:
    """Refuse a kind this AISRA does not know, and a stateful kind without a usable state."""
    if kind not in MODEL_KINDS:
        raise ModelError(
            f"model kind {kind!r} is not one this AISRA knows ({', '.join(MODEL_KINDS)}); "
            "it needs a newer AISRA",
            path,
        )
    if kind not in STATEFUL_KINDS:
        if state is not None:
            raise ModelError(f"a {kind!r} model has no state, but model.json gives one", path)
        return
    if not isinstance(state, dict) or any(k not in state for k in STATE_FIELDS):
        raise ModelError(f"a {kind!r} model needs a state with {', '.join(STATE_FIELDS)}", path)
    shape = state["shape"]
    if (
        not isinstance(shape, list)
        or not shape
        or shape[0] != 1
        or not all(isinstance(d, int) and not isinstance(d, bool) and d > 0 for d in shape)
    ):
        raise ModelError(f"state shape must be [1, …] positive integers, got {shape!r}", path)
    if state["init"] not in STATE_INITS:
        raise ModelError(f"state init must be one of {', '.join(STATE_INITS)}", path)
    gap = state["reset_gap"]
    if not (isinstance(gap, int | float) and math.isfinite(gap) and gap > 0):
        raise ModelError(f"state reset_gap must be a positive number of seconds, got {gap!r}", path)


def sha256_file(path: Path | str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_artifact(model_dir: Path | str, onnx_data: bytes, meta: ModelMeta) -> ModelMeta:
    """Write ``model.onnx`` and ``model.json`` to ``model_dir``: both appear together or neither.

    ``meta.onnx_sha256`` is set from ``onnx_data``; the meta is validated before anything is
    written. Returns the meta as written.
    """
    out = Path(model_dir)
    meta = replace(meta, onnx_sha256=hashlib.sha256(onnx_data).hexdigest())
    meta.validate(out / MODEL_JSON)
    with Staging() as staging:
        staging.path(out / MODEL_ONNX).write_bytes(onnx_data)
        write_json(staging.path(out / MODEL_JSON), meta.to_dict())
        staging.commit()
    return meta


def read_meta(model_dir: Path | str) -> ModelMeta:
    """Read and validate ``model.json`` (not the ONNX file; see :func:`check_artifact`)."""
    path = Path(model_dir) / MODEL_JSON
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ModelError("no model.json here", path) from None
    except OSError as e:
        raise ModelError(f"cannot read: {e.strerror}", path) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise ModelError(f"not valid JSON ({e.msg} at line {e.lineno})", path) from None
    try:
        return ModelMeta.from_dict(data, path)
    except TypeError as e:
        raise ModelError(f"malformed: {e}", path) from None


def check_artifact(model_dir: Path | str) -> tuple[ModelMeta, Path]:
    """Read ``model.json`` and check ``model.onnx`` against its SHA-256; return both."""
    meta = read_meta(model_dir)
    onnx_path = Path(model_dir) / MODEL_ONNX
    if not onnx_path.is_file():
        raise ModelError("no model.onnx here", onnx_path)
    digest = sha256_file(onnx_path)
    if digest != meta.onnx_sha256:
        raise ModelError(
            f"SHA-256 {digest[:12]}… does not match model.json's {meta.onnx_sha256[:12]}…",
            onnx_path,
        )
    return meta, onnx_path
