"""The PyTorch networks: the study's MLP and the graph that is exported to ONNX."""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import torch
from torch import nn

INITS = ("glorot_uniform", "uniform", "normal")


def init_linear(layer: nn.Linear, init: str, generator: torch.Generator | None = None) -> None:
    """Initialise a layer as Keras' initialisers of the same names do (biases zero)."""
    with torch.no_grad():
        if init == "glorot_uniform":
            nn.init.xavier_uniform_(layer.weight, generator=generator)
        elif init == "uniform":  # Keras RandomUniform(-0.05, 0.05)
            nn.init.uniform_(layer.weight, -0.05, 0.05, generator=generator)
        elif init == "normal":  # Keras RandomNormal(stddev=0.05)
            nn.init.normal_(layer.weight, 0.0, 0.05, generator=generator)
        else:
            raise ValueError(f"unknown init {init!r}; choose from {', '.join(INITS)}")
        layer.bias.zero_()


class MLP(nn.Module):
    """beams → hidden … → classes with ReLU; returns logits (softmax is in the exported graph)."""

    def __init__(
        self,
        n_inputs: int,
        hidden: Sequence[int],
        n_classes: int,
        init: str = "glorot_uniform",
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        sizes = [n_inputs, *hidden, n_classes]
        layers: list[nn.Module] = []
        for i, (a, b) in enumerate(itertools.pairwise(sizes)):
            lin = nn.Linear(a, b)
            init_linear(lin, init, generator)
            layers.append(lin)
            if i < len(sizes) - 2:
                layers.append(nn.ReLU())
        self.layers = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layers(x)


class ExportGraph(nn.Module):
    """Metres in, probabilities out: min-max scaling, the MLP, softmax.

    With ``features`` (and an :class:`MLP`, whose last module is the output layer) it returns
    ``(probabilities, features)``: ``features`` the input of the output layer (the last hidden
    layer after its ReLU; the scaled ranges when there is no hidden layer), the features that
    :mod:`aisra.adaptive_policy` adapts the output layer on.
    """

    scale: torch.Tensor
    offset: torch.Tensor

    def __init__(
        self,
        mlp: nn.Module,
        scale: npt.ArrayLike,
        offset: npt.ArrayLike,
        features: bool = False,
    ) -> None:
        super().__init__()
        self.mlp = mlp
        self.features = features and has_output_layer(mlp)
        self.register_buffer("scale", torch.as_tensor(np.asarray(scale, dtype=np.float32)))
        self.register_buffer("offset", torch.as_tensor(np.asarray(offset, dtype=np.float32)))

    def forward(self, ranges: torch.Tensor) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        x = ranges * self.scale + self.offset
        if not self.features:
            return torch.softmax(self.mlp(x), dim=-1)
        layers = self.mlp.layers
        assert isinstance(layers, nn.Sequential)
        h = layers[:-1](x)
        return torch.softmax(layers[-1](h), dim=-1), h


def has_output_layer(mlp: nn.Module) -> bool:
    """Whether ``mlp`` is laid out as :class:`MLP` (``layers`` ending in a Linear)."""
    layers = getattr(mlp, "layers", None)
    return isinstance(layers, nn.Sequential) and isinstance(layers[-1], nn.Linear)
