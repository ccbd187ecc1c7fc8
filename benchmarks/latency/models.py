"""The network to time: the default 360-184-184-3 MLP, and its weights as plain numpy or PyTorch.

The default network has fixed random weights (no training) and goes through
:func:`training.export.export_artifact`, the same export path as ``aisra-train``. For the
references, the weights are read back from the ONNX initializers, so a ``--model`` from anywhere
gets the same treatment.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.artifact import MODEL_ONNX
from aisra.errors import AisraError, ModelError

DEFAULT_BEAMS = 360
DEFAULT_HIDDEN = (184, 184)
DEFAULT_CLASSES = ["forward", "left", "right"]  # the study's final three classes
DEFAULT_SEED = 2019
LDS01_RANGE = (0.0, 3.5)  # m, the span the default scaler maps onto [0, 1]


def torch_available() -> bool:
    return importlib.util.find_spec("torch") is not None


def build_default_model(out_dir: Path, seed: int = DEFAULT_SEED) -> Path:
    """Export the default network with fixed random weights into ``out_dir``; return it.

    The biases are drawn too (the initialiser zeroes them), so the graph has the bias inputs a
    trained network's has.
    """
    if not torch_available():
        raise AisraError(
            "PyTorch is not installed, so the default network cannot be built; pass "
            "--model MODEL_DIR (a model.onnx + model.json from aisra-train)"
        )
    import torch
    from sklearn.preprocessing import MinMaxScaler

    from data_tools.scaler import scaler_to_dict
    from training.export import export_artifact
    from training.nets import MLP

    torch.manual_seed(seed)
    generator = torch.Generator().manual_seed(seed)
    mlp = MLP(DEFAULT_BEAMS, DEFAULT_HIDDEN, len(DEFAULT_CLASSES), generator=generator)
    with torch.no_grad():
        for layer in mlp.modules():
            if isinstance(layer, torch.nn.Linear):
                layer.bias.uniform_(-0.05, 0.05, generator=generator)
    lo, hi = LDS01_RANGE
    scaler = MinMaxScaler().fit(np.array([[lo] * DEFAULT_BEAMS, [hi] * DEFAULT_BEAMS]))
    export_artifact(
        mlp,
        out_dir,
        classes=DEFAULT_CLASSES,
        beams=DEFAULT_BEAMS,
        scaler=scaler_to_dict(scaler),
        training={"note": "aisra-bench default network: fixed random weights, not trained"},
    )
    return out_dir


@dataclass
class Dense:
    """``x @ weight + bias``, then ReLU if ``relu``; ``weight`` is ``(inputs, outputs)``."""

    weight: npt.NDArray[np.float32]
    bias: npt.NDArray[np.float32] | None = None
    relu: bool = False


@dataclass
class DenseChain:
    """A feed-forward graph as plain numpy: scale and offset, dense layers, softmax."""

    scale: npt.NDArray[np.float32] | None = None
    offset: npt.NDArray[np.float32] | None = None
    layers: list[Dense] = field(default_factory=list)
    softmax: bool = False

    def forward(self, x: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Probabilities (or logits, without softmax) for ``x`` of shape ``(n, inputs)``."""
        if self.scale is not None:
            x = x * self.scale
        if self.offset is not None:
            x = x + self.offset
        for layer in self.layers:
            x = x @ layer.weight
            if layer.bias is not None:
                x += layer.bias
            if layer.relu:
                np.maximum(x, 0.0, out=x)
        if self.softmax:
            x = np.exp(x - x.max(axis=-1, keepdims=True))
            x /= x.sum(axis=-1, keepdims=True)
        return x

    def is_mlp(self) -> bool:
        """Whether this is exactly scaling → (dense, ReLU)* → dense → softmax."""
        return (
            bool(self.layers)
            and self.softmax
            and all(layer.relu for layer in self.layers[:-1])
            and not self.layers[-1].relu
        )


def _attrs(node: Any) -> dict[str, Any]:
    from onnx import helper

    return {a.name: helper.get_attribute_value(a) for a in node.attribute}


def dense_chain_from_onnx(model_dir: Path) -> DenseChain:
    """Read ``model.onnx``'s weights (``onnx.numpy_helper``) into a :class:`DenseChain`.

    Supports the graphs ``aisra-train`` exports (Mul, Add, Gemm or MatMul + Add, Relu, Softmax
    over the last axis, one tensor flowing through); raises :class:`ModelError` for anything
    else.
    """
    import onnx
    from onnx import numpy_helper

    path = model_dir / MODEL_ONNX
    graph = onnx.load(str(path)).graph
    consts = {t.name: numpy_helper.to_array(t).astype(np.float32) for t in graph.initializer}
    for node in graph.node:
        if node.op_type == "Constant":
            consts[node.output[0]] = numpy_helper.to_array(_attrs(node)["value"]).astype(np.float32)
    chain = DenseChain()
    current = graph.input[0].name

    def operands(node: Any) -> tuple[list[str], list[np.ndarray]]:
        flowing = [i for i in node.input if i and i not in consts]
        if flowing != [current]:
            raise ModelError(
                f"numpy reference: node {node.name or node.op_type} does not continue the chain",
                path,
            )
        return list(node.input), [consts[i] for i in node.input if i in consts]

    for node in graph.node:
        op = node.op_type
        if op == "Constant":
            continue
        names, c = operands(node)
        if op in ("Mul", "Add") and len(c) == 1:
            if chain.layers:
                if op == "Mul" or chain.layers[-1].relu:
                    raise ModelError(f"numpy reference: unexpected {op} after a layer", path)
                last = chain.layers[-1]
                last.bias = c[0] if last.bias is None else last.bias + c[0]
            elif op == "Mul":
                chain.scale = c[0] if chain.scale is None else chain.scale * c[0]
                if chain.offset is not None:
                    chain.offset = chain.offset * c[0]
            else:
                chain.offset = c[0] if chain.offset is None else chain.offset + c[0]
        elif op == "Gemm":
            a = _attrs(node)
            if a.get("transA", 0):
                raise ModelError("numpy reference: Gemm with transA is not supported", path)
            weight = c[0].T if a.get("transB", 0) else c[0]
            weight = np.ascontiguousarray(weight * a.get("alpha", 1.0), dtype=np.float32)
            bias = c[1] * a.get("beta", 1.0) if len(c) > 1 else None
            chain.layers.append(Dense(weight, bias))
        elif op == "MatMul" and len(c) == 1 and names[0] == current:
            chain.layers.append(Dense(np.ascontiguousarray(c[0])))
        elif op == "Relu" and chain.layers:
            chain.layers[-1].relu = True
        elif op == "Softmax" and _attrs(node).get("axis", -1) in (-1, 1):
            chain.softmax = True
        else:
            raise ModelError(f"numpy reference: unsupported node {op}", path)
        current = node.output[0]
    if current != graph.output[0].name:
        raise ModelError("numpy reference: the chain does not end at the graph's output", path)
    return chain


def torch_forward(chain: DenseChain) -> Callable[[npt.NDArray[np.float32]], np.ndarray]:
    """PyTorch eager on the same weights: ``training.nets.ExportGraph`` around an ``MLP``.

    PyTorch runs with one intra-op thread, as a node serving one scan at a time would: for batch
    1 its thread pool only adds wake-up latency and competes with onnxruntime's.
    """
    import torch

    from training.nets import MLP, ExportGraph

    if not chain.is_mlp():
        raise ModelError("the graph is not scaling → MLP → softmax; no PyTorch twin")
    sizes = [chain.layers[0].weight.shape[0]] + [layer.weight.shape[1] for layer in chain.layers]
    mlp = MLP(sizes[0], sizes[1:-1], sizes[-1])
    linears = [m for m in mlp.modules() if isinstance(m, torch.nn.Linear)]
    with torch.no_grad():
        for lin, layer in zip(linears, chain.layers, strict=True):
            lin.weight.copy_(torch.from_numpy(np.ascontiguousarray(layer.weight.T)))
            if layer.bias is not None:
                lin.bias.copy_(torch.from_numpy(layer.bias))
    n = sizes[0]
    scale = chain.scale if chain.scale is not None else np.ones(n, np.float32)
    offset = chain.offset if chain.offset is not None else np.zeros(n, np.float32)
    graph = ExportGraph(mlp, scale, offset).eval()
    torch.set_num_threads(1)

    def forward(x: npt.NDArray[np.float32]) -> np.ndarray:
        with torch.inference_mode():
            out: np.ndarray = graph(torch.from_numpy(x.reshape(-1, n))).numpy()
        return out

    return forward
