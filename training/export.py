"""Export a trained network as the model artifact (``model.onnx`` + ``model.json``)."""

from __future__ import annotations

import contextlib
import datetime as dt
import io
import logging
import platform
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
from torch import nn

from aisra import __version__
from aisra.artifact import ModelMeta, write_artifact
from aisra.errors import ModelError
from aisra.labels import DEFAULT_VELOCITIES
from aisra.scan import RANGE_MAX, InvalidValue
from data_tools.scaler import scaler_arrays
from training.nets import ExportGraph

INPUT_NAME = "ranges"
OUTPUT_NAME = "probabilities"
FEATURES_NAME = "features"  # the MLP's last hidden layer, the input of aisra.adaptive_policy
# What the oldest onnxruntime that pyproject allows (1.17) loads: ONNX IR 9 and the default
# domain's opsets up to 20. Every exported graph is made for it (:func:`for_oldest_runtime`), so
# a robot whose onnxruntime is a board's older build still runs our models. onnxruntime 1.17
# refuses IR 10 ("Unsupported model IR version: 10, max supported IR version: 9"), which is what
# the dynamo exporter writes; nothing of IR 10 (4-bit types, function overloads) is used.
ONNX_IR_VERSION = 9
ONNX_OPSET = 20
_IR10_TYPES = (21, 22)  # TensorProto UINT4, INT4


def software_versions() -> dict[str, str]:
    import onnx
    import onnxruntime

    return {
        "aisra": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        "onnx": onnx.__version__,
        "onnxruntime": onnxruntime.__version__,
    }


def torch_to_onnx(
    graph: nn.Module,
    example: tuple[torch.Tensor, ...],
    input_names: list[str],
    output_names: list[str],
    dynamic_shapes: tuple[dict[int, Any], ...] | None = None,
) -> bytes:
    """The ONNX serialisation of ``graph`` (PyTorch's dynamo exporter, its chatter silenced)."""
    graph = graph.eval()
    buf = io.BytesIO()
    quiet = logging.getLogger("torch.onnx")
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        warnings.simplefilter("ignore")
        program = torch.onnx.export(
            graph,
            example,
            input_names=input_names,
            output_names=output_names,
            dynamic_shapes=dynamic_shapes,
            opset_version=ONNX_OPSET,
            dynamo=True,
            verbose=False,
        )
        assert program is not None
        program.save(buf)  # type: ignore[arg-type]
    quiet.setLevel(level)
    return for_oldest_runtime(buf.getvalue())


def for_oldest_runtime(data: bytes) -> bytes:
    """``data`` as a model the oldest allowed onnxruntime loads: IR :data:`ONNX_IR_VERSION`,
    opset at most :data:`ONNX_OPSET`. Raises :class:`ModelError` where the graph needs more."""
    import onnx

    model = onnx.load_from_string(data)
    name = model.graph.name or "the exported graph"
    for imp in model.opset_import:
        if imp.domain in ("", "ai.onnx") and imp.version > ONNX_OPSET:
            raise ModelError(
                f"{name}: opset {imp.version} is newer than {ONNX_OPSET}, the newest that "
                "onnxruntime 1.17 (the oldest this project allows) runs"
            )
    for fn in model.functions:
        if fn.overload or len(fn.value_info):
            raise ModelError(f"{name}: function {fn.name!r} uses IR 10 (overload, value_info)")
    typed = [*model.graph.input, *model.graph.output, *model.graph.value_info]
    elem_types = [t.data_type for t in model.graph.initializer]
    elem_types += [v.type.tensor_type.elem_type for v in typed]
    if any(t in _IR10_TYPES for t in elem_types):
        raise ModelError(f"{name}: a 4-bit tensor type needs IR 10")
    model.ir_version = min(model.ir_version, ONNX_IR_VERSION)
    onnx.checker.check_model(model)
    out: bytes = model.SerializeToString()
    return out


def onnx_bytes(graph: nn.Module, beams: int, features: bool = False) -> bytes:
    """The ONNX serialisation of ``graph`` with a dynamic batch axis (outputs probabilities,
    and the features when ``features``)."""
    example = (torch.zeros(2, beams, dtype=torch.float32),)
    batch = ({0: torch.export.Dim("batch")},)
    outputs = [OUTPUT_NAME, FEATURES_NAME] if features else [OUTPUT_NAME]
    return torch_to_onnx(graph, example, [INPUT_NAME], outputs, batch)


def output_layer(data: bytes) -> tuple[bytes, dict[str, Any]]:
    """Where the exported MLP's output layer is, for :mod:`aisra.adaptive_policy`: the graph's
    ``features → Gemm|MatMul(+Add) → Softmax`` node(s), as ``model.json``'s
    ``training.readout`` (``features``, ``weights``, ``bias``, ``layout``: ``"out_in"`` for a
    Gemm with ``transB`` (PyTorch's ``[classes, features]``), else ``"in_out"``). The exporter
    drops an all-zero bias; it is put back as an initializer so the readout can replace it."""
    import onnx
    from onnx import numpy_helper

    model = onnx.load_from_string(data)
    g = model.graph
    inits = {t.name: t for t in g.initializer}
    gemm = next((n for n in g.node if n.op_type == "Gemm" and n.input[0] == FEATURES_NAME), None)
    if gemm is None or gemm.input[1] not in inits:
        raise ModelError("the exported graph has no Gemm on its features output")
    attrs = {a.name: onnx.helper.get_attribute_value(a) for a in gemm.attribute}
    if attrs.get("transA", 0) != 0 or attrs.get("alpha", 1.0) != 1.0:
        raise ModelError("the exported output layer is a Gemm with transA or alpha")
    if len(gemm.input) > 2 and attrs.get("beta", 1.0) != 1.0:
        raise ModelError("the exported output layer is a Gemm with a scaled bias")
    trans_b = attrs.get("transB", 0) == 1
    weight = inits[gemm.input[1]]
    n_out = weight.dims[0] if trans_b else weight.dims[1]
    if len(gemm.input) >= 3 and gemm.input[2] and gemm.input[2] not in inits:
        raise ModelError(
            f"graph {g.name!r}: the output layer's Gemm bias {gemm.input[2]!r} is computed by a "
            "node, not an initializer, so the readout cannot replace it"
        )
    if len(gemm.input) < 3 or not gemm.input[2]:
        bias_name = gemm.input[1].rsplit(".", 1)[0] + ".bias"
        g.initializer.append(numpy_helper.from_array(np.zeros(n_out, np.float32), bias_name))
        del gemm.input[2:]
        gemm.input.append(bias_name)
        for a in gemm.attribute:
            if a.name == "beta":
                a.f = 1.0
        data = model.SerializeToString()
    readout = {
        "features": FEATURES_NAME,
        "weights": gemm.input[1],
        "bias": gemm.input[2],
        "layout": "out_in" if trans_b else "in_out",
    }
    return data, readout


def logit_margin(graph: ExportGraph, rows: npt.NDArray[np.float32] | None) -> float:
    """The median over ``rows`` of the top logit minus the mean of the others: the logit that
    :mod:`aisra.adaptive_policy` teaches a corrected class (the others 0), so that a correction is
    as confident as the trained model typically is. 1 without rows."""
    if rows is None or len(rows) == 0:
        return 1.0
    mlp: nn.Module = graph.mlp
    with torch.no_grad():
        x = torch.as_tensor(np.asarray(rows, dtype=np.float32))
        z = mlp(x * graph.scale + graph.offset).numpy().astype(np.float64)
    top = z.max(axis=1)
    others = (z.sum(axis=1) - top) / max(z.shape[1] - 1, 1)
    return max(float(np.median(top - others)), 1.0)


def artifact_meta(
    *,
    classes: list[str],
    beams: int,
    scaler: dict[str, Any],
    invalid_value: InvalidValue = RANGE_MAX,
    velocities: Mapping[str, tuple[float, float] | list[float]] | None = None,
    training: dict[str, Any] | None = None,
    metrics: dict[str, Any] | None = None,
    dataset_sha256: str | None = None,
    laser: dict[str, Any] | None = None,
    **fields: Any,
) -> ModelMeta:
    """``model.json`` for a freshly trained model (versions and time filled in; the SHA-256 is
    set when :func:`aisra.artifact.write_artifact` writes it). ``fields``: e.g. kind, state."""
    vel = dict(DEFAULT_VELOCITIES) | dict(velocities or {})
    return ModelMeta(
        classes=list(classes),
        beams=beams,
        invalid_value=invalid_value,
        scaler=scaler,
        velocities={c: [float(v) for v in vel[c]] for c in classes},
        onnx_sha256="",
        training=training or {},
        metrics=metrics or {},
        dataset_sha256=dataset_sha256,
        laser=laser,
        versions=software_versions(),
        created=dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        **fields,
    )


def export_artifact(
    mlp: nn.Module,
    out_dir: Path | str,
    *,
    classes: list[str],
    beams: int,
    scaler: dict[str, Any],
    invalid_value: InvalidValue = RANGE_MAX,
    velocities: Mapping[str, tuple[float, float] | list[float]] | None = None,
    training: dict[str, Any] | None = None,
    metrics: dict[str, Any] | None = None,
    dataset_sha256: str | None = None,
    train_rows: npt.NDArray[np.float32] | None = None,
    laser: dict[str, Any] | None = None,
) -> ModelMeta:
    """Write ``model.onnx`` and ``model.json`` to ``out_dir`` atomically and return the meta.

    An :class:`training.nets.MLP` is exported with its last hidden layer as a second output
    (``features``) and ``training.readout`` says where its output layer is (see
    :func:`output_layer`), so that the node can adapt it on line; ``train_rows`` (ranges in
    metres, e.g. the train split) set the correction's target logit (:func:`logit_margin`)."""
    scale, offset = scaler_arrays(scaler)
    if scale.shape[0] != beams:
        raise ModelError(f"the scaler has {scale.shape[0]} features but the model {beams} beams")
    graph = ExportGraph(mlp, scale, offset, features=True)
    data = onnx_bytes(graph, beams, features=graph.features)
    if graph.features:
        data, readout = output_layer(data)
        readout["target"] = logit_margin(graph, train_rows)
        training = (training or {}) | {"readout": readout}
    meta = artifact_meta(
        classes=classes,
        beams=beams,
        scaler=scaler,
        invalid_value=invalid_value,
        velocities=velocities,
        training=training,
        metrics=metrics,
        dataset_sha256=dataset_sha256,
        laser=laser,
    )
    return write_artifact(out_dir, data, meta)


def torch_probabilities(
    mlp: nn.Module, scaler: dict[str, Any], x: npt.NDArray[np.float32]
) -> npt.NDArray[np.float32]:
    """What the exported graph computes, in PyTorch (for the parity check)."""
    scale, offset = scaler_arrays(scaler)
    graph = ExportGraph(mlp, scale, offset).eval()
    with torch.no_grad():
        return graph(torch.as_tensor(np.asarray(x, dtype=np.float32))).numpy()


__all__ = [
    "artifact_meta",
    "export_artifact",
    "for_oldest_runtime",
    "logit_margin",
    "onnx_bytes",
    "output_layer",
    "software_versions",
    "torch_probabilities",
    "torch_to_onnx",
]
