"""A hand-weighted test model: no training, no torch, the same answer on every machine.

The graph reads the class scenes of :mod:`harness.synthetic` by construction. Class ``k`` of
:data:`aisra.labels.CLASS_NAMES` owns the canonical beams within
:data:`harness.synthetic.OBSTACLE_HALF_WIDTH` (12°) of its bearing ``20° + 40°·k`` (25 beams on
the 360-beam grid; the sectors do not overlap), and its logit is

    logit_k = −GAIN · (mean range over class k's beams, in metres)

so the class whose sector is nearest wins. A scene with a wall at ``d`` all round and one
obstacle filling class ``k``'s sector at ``r`` gives ``p_k = 1 / (1 + 8·exp(−GAIN·(d − r)))``;
two such obstacles give each about one half. The graph is what ``aisra-train`` exports, with the
MLP replaced by one fixed linear layer: ``ranges · scale + min`` (the min-max scaler of
:data:`SCALER_RANGE`), ``MatMul``, ``Add``, ``Softmax``.

The artifact is committed under ``tests/fixtures/sector_model`` so that a robot-like
environment (numpy and onnxruntime only) can run the safety layer's tests; regenerate it with
``python -m harness.sector_model tests/fixtures/sector_model`` (needs the ``onnx`` package,
imported lazily). The output is byte-for-byte deterministic: no timestamps, no versions.

The committed fixture is an MLP exported *before* on-line adaptation (no features output), as
older models are: it loads and drives but cannot adapt. ``--features`` writes the adaptable
variant (:func:`write_sector_model` with ``features=True``): the same graph with the scaled
ranges (the input of its one linear layer) as a second output ``features``, and
``training.readout`` naming ``weight`` (``[beams, classes]``, layout ``in_out``) and ``bias``,
as :mod:`aisra.adaptive_policy` reads them (a torch-free adaptable MLP for tests).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.artifact import ModelMeta, write_artifact
from aisra.labels import CLASS_NAMES, DEFAULT_VELOCITIES
from aisra.scan import RANGE_MAX, canonical_angles
from data_tools.scaler import KIND
from harness.synthetic import OBSTACLE_HALF_WIDTH, class_bearing

GAIN = 4.0  # logit per metre of a sector's mean range
SCALER_RANGE = (0.0, 3.5)  # m, mapped onto [0, 1] inside the graph (the LDS-01's span)
BEAMS = 360
OPSET = 17
IR_VERSION = 8
INPUT_NAME = "ranges"
OUTPUT_NAME = "probabilities"
FEATURES_NAME = "features"
FIXTURE = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "sector_model"


def sector_beams(class_name: str, beams: int = BEAMS) -> npt.NDArray[np.intp]:
    """Canonical beams within the obstacle half-width of ``class_name``'s bearing."""
    d = canonical_angles(beams) - class_bearing(class_name)
    off = np.abs(np.mod(d + math.pi, 2.0 * math.pi) - math.pi)
    return np.flatnonzero(off <= OBSTACLE_HALF_WIDTH + 1e-9)


def scaler_dict(beams: int = BEAMS) -> dict[str, object]:
    """The min-max scaler of :data:`SCALER_RANGE` in ``model.json``'s layout."""
    lo, hi = SCALER_RANGE
    scale = 1.0 / (hi - lo)
    return {
        "kind": KIND,
        "feature_range": [0.0, 1.0],
        "n_samples_seen": 2,
        "data_min": [lo] * beams,
        "data_max": [hi] * beams,
        "scale": [scale] * beams,
        "min": [-lo * scale] * beams,
    }


def sector_weights(
    classes: Sequence[str] = CLASS_NAMES, beams: int = BEAMS
) -> npt.NDArray[np.float32]:
    """``(beams, classes)`` weights on *scaled* ranges: −GAIN × mean sector range in metres."""
    lo, hi = SCALER_RANGE
    w = np.zeros((beams, len(classes)), dtype=np.float64)
    for k, name in enumerate(classes):
        idx = sector_beams(name, beams)
        w[idx, k] = -GAIN * (hi - lo) / len(idx)
    return w.astype(np.float32)


def onnx_bytes(
    classes: Sequence[str] = CLASS_NAMES, beams: int = BEAMS, features: bool = False
) -> bytes:
    """The serialised graph: float32 ``[batch, beams]`` → ``[batch, classes]`` probabilities
    (and, with ``features``, the scaled ranges ``[batch, beams]`` as a second output)."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    lo, hi = SCALER_RANGE
    scale = np.full(beams, 1.0 / (hi - lo), dtype=np.float32)
    offset = np.full(beams, -lo / (hi - lo), dtype=np.float32)
    bias = np.zeros(len(classes), dtype=np.float32)
    inits = [
        numpy_helper.from_array(scale, "scale"),
        numpy_helper.from_array(offset, "offset"),
        numpy_helper.from_array(sector_weights(classes, beams), "weight"),
        numpy_helper.from_array(bias, "bias"),
    ]
    nodes = [
        helper.make_node("Mul", [INPUT_NAME, "scale"], ["scaled"], name="scale"),
        helper.make_node("Add", ["scaled", "offset"], ["shifted"], name="offset"),
        helper.make_node("MatMul", ["shifted", "weight"], ["product"], name="linear"),
        helper.make_node("Add", ["product", "bias"], ["logits"], name="bias"),
        helper.make_node("Softmax", ["logits"], [OUTPUT_NAME], name="softmax", axis=-1),
    ]
    outputs = [
        helper.make_tensor_value_info(OUTPUT_NAME, TensorProto.FLOAT, ["batch", len(classes)])
    ]
    if features:
        nodes.append(helper.make_node("Identity", ["shifted"], [FEATURES_NAME], name="features"))
        outputs.append(
            helper.make_tensor_value_info(FEATURES_NAME, TensorProto.FLOAT, ["batch", beams])
        )
    graph = helper.make_graph(
        nodes,
        "sector_model",
        [helper.make_tensor_value_info(INPUT_NAME, TensorProto.FLOAT, ["batch", beams])],
        outputs,
        inits,
    )
    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("", OPSET)],
        producer_name="harness.sector_model",
        ir_version=IR_VERSION,
    )
    onnx.checker.check_model(model)
    data: bytes = model.SerializeToString(deterministic=True)
    return data


def write_sector_model(
    out_dir: Path | str,
    classes: Sequence[str] = CLASS_NAMES,
    beams: int = BEAMS,
    features: bool = False,
) -> ModelMeta:
    """Write ``model.onnx`` and ``model.json`` to ``out_dir`` (created if need be); with
    ``features`` the adaptable variant (see the module doc)."""
    training: dict[str, object] = {
        "hand_weighted": True,
        "generator": "harness/sector_model.py",
        "gain_per_m": GAIN,
        "sector_half_width_deg": round(math.degrees(OBSTACLE_HALF_WIDTH), 6),
    }
    if features:
        training["readout"] = {
            "features": FEATURES_NAME,
            "weights": "weight",
            "bias": "bias",
            "layout": "in_out",
            "target": GAIN,
        }
    meta = ModelMeta(
        classes=list(classes),
        beams=beams,
        invalid_value=RANGE_MAX,
        scaler=scaler_dict(beams),
        velocities={c: [float(v) for v in DEFAULT_VELOCITIES[c]] for c in classes},
        onnx_sha256="",
        training=training,
    )
    return write_artifact(out_dir, onnx_bytes(classes, beams, features), meta)


def fixture_with(out: Path, edit: Callable[[dict[str, Any]], None]) -> Path:
    """A copy of the committed sector model at ``out`` whose ``model.json`` ``edit`` changed
    (what a model trained elsewhere would record, without training one); returns ``out``."""
    shutil.copytree(FIXTURE, out)
    path = out / "model.json"
    meta = json.loads(path.read_text(encoding="utf-8"))
    edit(meta)
    path.write_text(json.dumps(meta), encoding="utf-8")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("out_dir", nargs="?", type=Path, default=FIXTURE)
    parser.add_argument(
        "--features", action="store_true", help="the adaptable variant (a features output)"
    )
    args = parser.parse_args(argv)
    write_sector_model(args.out_dir, features=args.features)
    print(args.out_dir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = [
    "FIXTURE",
    "GAIN",
    "SCALER_RANGE",
    "onnx_bytes",
    "scaler_dict",
    "sector_beams",
    "sector_weights",
    "write_sector_model",
]
