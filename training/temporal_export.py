"""ONNX export of one step of a model with memory, and the step-by-step parity check.

Both step graphs take ``ranges [1, beams]`` (metres, preprocessed as for the MLP; the min-max
scaling is inside the graph) and a state, and return ``probabilities [1, classes]`` and the new
state:

- ESN: ``state [1, units]`` → ``state_out [1, units]``; the initial state is zeros.
- history: ``state [1, window, beams]`` (the previous scans in metres, newest first) →
  ``state_out`` (this scan prepended, the oldest dropped); the initial state is the first scan
  repeated (``model.json`` ``state.init`` ``"repeat_scan"``).

:func:`sequence_parity` runs whole test sequences through onnxruntime, carrying the state from
step to step and resetting it where the training code does, and compares with the reference
implementation (:meth:`training.esn.ESNClassifier.predict_proba` in float64, or the history
MLP in PyTorch).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
from sklearn.pipeline import Pipeline
from torch import nn

from aisra.artifact import ModelMeta, write_artifact
from aisra.errors import AisraError
from aisra.policy import OnnxPolicy
from aisra.scan import InvalidValue
from data_tools.scaler import scaler_arrays
from training.esn import ESNClassifier
from training.export import INPUT_NAME, OUTPUT_NAME, artifact_meta, torch_to_onnx
from training.history import SequenceMLP
from training.temporal import segment_starts, split_meta

STATE_IN = "state"
STATE_OUT = "state_out"
# Largest |Δp| allowed between onnxruntime (float32, state carried) and the reference. The ESN's
# reference runs in float64; a contracting reservoir (spectral radius < 1, leak) does not let the
# float32 rounding grow with the sequence length.
STEP_TOLERANCE = {"esn": 5e-4, "history": 1e-5}


class ESNStep(nn.Module):
    """One ESN step in float32: scale, pool, leaky tanh update, readout, softmax."""

    scale: torch.Tensor
    offset: torch.Tensor
    index: torch.Tensor
    W_in_T: torch.Tensor
    W_T: torch.Tensor
    b: torch.Tensor
    W_out: torch.Tensor
    b_out: torch.Tensor

    def __init__(self, esn: ESNClassifier, scale: npt.ArrayLike, offset: npt.ArrayLike) -> None:
        super().__init__()

        def f32(a: npt.ArrayLike) -> torch.Tensor:
            return torch.as_tensor(np.asarray(a, dtype=np.float32))

        self.register_buffer("scale", f32(scale))
        self.register_buffer("offset", f32(offset))
        self.register_buffer("index", torch.as_tensor(esn.pool_index_.astype(np.int64)))
        self.register_buffer("W_in_T", f32(esn.W_in_.T))
        self.register_buffer("W_T", f32(esn.W_.T))
        self.register_buffer("b", f32(esn.b_))
        self.register_buffer("W_out", f32(esn.W_out_[:-1] * esn.temperature_))
        self.register_buffer("b_out", f32(esn.W_out_[-1] * esn.temperature_))
        self.leak = float(esn.leak)

    def forward(self, ranges: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, ...]:
        x = ranges * self.scale + self.offset
        u = x[:, self.index].amin(dim=-1)
        pre = u @ self.W_in_T + state @ self.W_T + self.b
        new = (1.0 - self.leak) * state + self.leak * torch.tanh(pre)
        probs = torch.softmax(new @ self.W_out + self.b_out, dim=-1)
        return probs, new


class HistoryStep(nn.Module):
    """One history step: scale the scan and its window, build the features, MLP, softmax."""

    scale: torch.Tensor
    offset: torch.Tensor

    def __init__(self, model: SequenceMLP, scale: npt.ArrayLike, offset: npt.ArrayLike) -> None:
        super().__init__()
        self.mlp = model.model_
        self.diff = model.features == "diff"
        self.window = int(model.window)
        self.register_buffer("scale", torch.as_tensor(np.asarray(scale, dtype=np.float32)))
        self.register_buffer("offset", torch.as_tensor(np.asarray(offset, dtype=np.float32)))

    def forward(self, ranges: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, ...]:
        x = ranges * self.scale + self.offset
        prev = state * self.scale + self.offset
        if self.diff:
            prev = x.unsqueeze(1) - prev
        feats = torch.cat([x, prev.reshape(1, -1)], dim=1)
        probs = torch.softmax(self.mlp(feats), dim=-1)
        new = torch.cat([ranges.unsqueeze(1), state[:, : self.window - 1]], dim=1)
        return probs, new


def step_graph(kind: str, estimator: Any, scaler: dict[str, Any]) -> tuple[nn.Module, list[int]]:
    """The step module and its state shape."""
    scale, offset = scaler_arrays(scaler)
    if kind == "esn":
        return ESNStep(estimator, scale, offset).eval(), [1, int(estimator.units)]
    if kind == "history":
        return HistoryStep(estimator, scale, offset).eval(), [1, int(estimator.window), len(scale)]
    raise AisraError(f"no step graph for model kind {kind!r}")


def step_onnx_bytes(graph: nn.Module, beams: int, state_shape: list[int]) -> bytes:
    example = (torch.zeros(1, beams), torch.zeros(*state_shape))
    return torch_to_onnx(graph, example, [INPUT_NAME, STATE_IN], [OUTPUT_NAME, STATE_OUT])


def export_step_artifact(
    kind: str,
    estimator: Any,
    out_dir: Path | str,
    *,
    classes: list[str],
    beams: int,
    scaler: dict[str, Any],
    invalid_value: InvalidValue,
    training: dict[str, Any] | None = None,
    metrics: dict[str, Any] | None = None,
    dataset_sha256: str | None = None,
    velocities: dict[str, list[float]] | None = None,
    laser: dict[str, Any] | None = None,
) -> ModelMeta:
    """Write the step graph and its ``model.json`` (kind, state shape, reset rules)."""
    graph, shape = step_graph(kind, estimator, scaler)
    data = step_onnx_bytes(graph, beams, shape)
    if kind == "esn":  # where aisra.adaptive_policy finds the readout it adapts on line
        readout: dict[str, Any] = {"weights": "W_out", "bias": "b_out", "features": STATE_OUT}
        readout["temperature"] = float(getattr(estimator, "temperature_", 1.0))
        training = (training or {}) | {"readout": readout}
    meta = artifact_meta(
        classes=classes,
        beams=beams,
        scaler=scaler,
        invalid_value=invalid_value,
        training=training,
        metrics=metrics,
        dataset_sha256=dataset_sha256,
        velocities=velocities,
        laser=laser,
        kind=kind,
        state={
            "input": STATE_IN,
            "output": STATE_OUT,
            "shape": shape,
            "init": "zeros" if kind == "esn" else "repeat_scan",
            "reset_gap": float(estimator.reset_gap),
            "reset_on": ["node start", "watchdog", "enable", "stamp gap > reset_gap"],
            "washout": int(getattr(estimator, "washout", 0)),
        },
    )
    return write_artifact(out_dir, data, meta)


def onnx_sequence(
    policy: OnnxPolicy, X: npt.NDArray[np.float64], reset_gap: float
) -> npt.NDArray[np.float32]:
    """onnxruntime over rows ``[ranges…, recording, t]`` in order, the state carried from step
    to step and reset at each segment's start."""
    ranges, rec, t = split_meta(X)
    starts = segment_starts(rec, t, reset_gap)
    out = np.empty((len(ranges), len(policy.classes)), dtype=np.float32)
    r32 = ranges.astype(np.float32)
    for i in range(len(r32)):
        if starts[i]:
            policy.reset_state()
        out[i] = policy.step_proba(r32[i])
    return out


def sequence_parity(
    model_dir: Path, pipe: Pipeline, kind: str, X: npt.NDArray[np.float64]
) -> dict[str, Any]:
    """The exported step graph on whole sequences against the reference; raise on a mismatch."""
    est = pipe["mlp"]
    policy = OnnxPolicy(model_dir)
    onnx_p = onnx_sequence(policy, X, float(est.reset_gap))
    ref = pipe.predict_proba(X)
    diff = float(np.abs(onnx_p.astype(np.float64) - ref).max()) if len(X) else 0.0
    flips = int((onnx_p.argmax(axis=1) != ref.argmax(axis=1)).sum())
    tol = STEP_TOLERANCE[kind]
    _, rec, t = split_meta(X)
    starts = segment_starts(rec, t, float(est.reset_gap))
    longest = int(np.diff(np.flatnonzero(np.r_[starts, True])).max()) if len(X) else 0
    if flips or not diff <= tol:
        raise AisraError(
            f"ONNX step parity check failed on {len(X)} test steps: {flips} predicted class(es) "
            f"differ, max |probability difference| {diff:.3g} (tolerance {tol:g}); no model "
            "written",
            model_dir,
        )
    return {
        "rows": len(X),
        "sequences": int(starts.sum()),
        "longest_sequence": longest,
        "max_abs_diff": diff,
        "tolerance": tol,
        "state": "carried step to step through onnxruntime",
    }


__all__ = [
    "STEP_TOLERANCE",
    "ESNStep",
    "HistoryStep",
    "export_step_artifact",
    "onnx_sequence",
    "sequence_parity",
    "step_graph",
]
