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
            dynamo=True,
            verbose=False,
        )
        assert program is not None
        program.save(buf)  # type: ignore[arg-type]
    quiet.setLevel(level)
    return buf.getvalue()


def onnx_bytes(graph: nn.Module, beams: int) -> bytes:
    """The ONNX serialisation of ``graph`` with a dynamic batch axis."""
    example = (torch.zeros(2, beams, dtype=torch.float32),)
    batch = ({0: torch.export.Dim("batch")},)
    return torch_to_onnx(graph, example, [INPUT_NAME], [OUTPUT_NAME], batch)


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
) -> ModelMeta:
    """Write ``model.onnx`` and ``model.json`` to ``out_dir`` atomically and return the meta."""
    scale, offset = scaler_arrays(scaler)
    if scale.shape[0] != beams:
        raise ModelError(f"the scaler has {scale.shape[0]} features but the model {beams} beams")
    graph = ExportGraph(mlp, scale, offset)
    data = onnx_bytes(graph, beams)
    meta = artifact_meta(
        classes=classes,
        beams=beams,
        scaler=scaler,
        invalid_value=invalid_value,
        velocities=velocities,
        training=training,
        metrics=metrics,
        dataset_sha256=dataset_sha256,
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
    "onnx_bytes",
    "software_versions",
    "torch_probabilities",
    "torch_to_onnx",
]
