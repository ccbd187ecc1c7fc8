"""The fast CPU training loop: one epoch of an MLP with its backward pass written out by hand.

The data sit in memory as tensors; each epoch gathers them once in a shuffled order and the
batches are contiguous slices of that copy: no per-sample Python, no ``DataLoader``. For the
study's small dense layers at batch 64 the per-operation cost of autograd (building and walking a
graph, allocating gradients) is a large share of each step, so the forward and backward passes of
the Linear/ReLU stack are written out: about twenty tensor operations per batch, the weight
gradients computed into preallocated ``.grad`` buffers, then one (fused) optimizer step. The
gradients are those autograd gives for the (optionally class-weighted) mean cross-entropy;
``tests/training`` checks them against autograd.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def linear_layers(model: nn.Module) -> list[nn.Linear]:
    """The Linear layers of a ``training.nets.MLP`` (Linear, ReLU, …, Linear), checked."""
    layers = list(getattr(model, "layers", []))
    linears = layers[0::2]
    ok = (
        bool(layers)
        and len(layers) % 2 == 1
        and all(isinstance(m, nn.Linear) for m in linears)
        and all(isinstance(m, nn.ReLU) for m in layers[1::2])
    )
    if not ok:
        raise TypeError("train_epoch needs a training.nets.MLP (Linear and ReLU layers)")
    return linears  # type: ignore[return-value]


def _batch_step(
    linears: list[nn.Linear],
    xb: torch.Tensor,
    yb: torch.Tensor,
    eye: torch.Tensor,
    weight: torch.Tensor | None,
) -> torch.Tensor:
    """Forward, backward into each layer's ``.grad``; returns the batch's logits."""
    acts = [xb]
    h = xb
    last = len(linears) - 1
    for i, lin in enumerate(linears):
        h = torch.addmm(lin.bias, h, lin.weight.t())
        if i < last:
            h = h.relu_()
        acts.append(h)
    # d(mean cross-entropy)/d(logits) = (softmax - one-hot) / batch, or weighted by class.
    d = torch.softmax(h, dim=1).sub_(eye.index_select(0, yb))
    if weight is None:
        d = d.div_(yb.shape[0])
    else:
        w = weight.index_select(0, yb)
        d = d.mul_((w / w.sum()).unsqueeze(1))
    for i in range(last, -1, -1):
        lin, a = linears[i], acts[i]
        torch.mm(d.t(), a, out=lin.weight.grad)
        torch.sum(d, dim=0, out=lin.bias.grad)
        if i:
            d = torch.ops.aten.threshold_backward(torch.mm(d, lin.weight), a, 0.0)
    return h


def train_epoch(
    model: nn.Module,
    optimizer: torch.optim.Optimizer,
    x: torch.Tensor,
    y: torch.Tensor,
    batch_size: int,
    generator: torch.Generator,
    weight: torch.Tensor | None = None,
) -> tuple[float, float]:
    """One epoch over ``(x, y)`` in a shuffled order; (loss, accuracy) of the batches' logits."""
    linears = linear_layers(model)
    for lin in linears:
        for p in (lin.weight, lin.bias):
            if p.grad is None or p.grad.shape != p.shape:
                p.grad = torch.zeros_like(p)
    n = x.shape[0]
    order = torch.randperm(n, generator=generator)
    xs = x.index_select(0, order)
    ys = y.index_select(0, order)
    eye = torch.eye(linears[-1].out_features, dtype=x.dtype)
    outputs: list[torch.Tensor] = []
    model.train()
    with torch.no_grad():
        for start in range(0, n, batch_size):
            yb = ys[start : start + batch_size]
            outputs.append(_batch_step(linears, xs[start : start + batch_size], yb, eye, weight))
            optimizer.step()
        # The epoch's figures, once, from the logits each batch had before its step.
        logits = torch.cat(outputs)
        loss = float(F.cross_entropy(logits, ys, weight=weight))
        accuracy = int((logits.argmax(dim=1) == ys).sum()) / n
    return loss, accuracy


__all__ = ["linear_layers", "train_epoch"]
