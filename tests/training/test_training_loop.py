"""The hand-written backward pass of ``training.loop`` gives autograd's gradients and steps."""

from __future__ import annotations

import copy

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from training.estimator import make_optimizer
from training.loop import linear_layers, train_epoch
from training.nets import MLP


@pytest.mark.parametrize("weighted", [False, True])
@pytest.mark.parametrize("optimizer", ["adam", "rmsprop", "sgd"])
def test_one_epoch_matches_autograd(weighted: bool, optimizer: str) -> None:
    g = torch.Generator().manual_seed(0)
    x = torch.rand(50, 12, generator=g)
    y = torch.randint(0, 4, (50,), generator=g)
    weight = torch.tensor([0.5, 1.0, 2.0, 3.0]) if weighted else None
    ours = MLP(12, [9, 7], 4, generator=torch.Generator().manual_seed(1))
    ref = copy.deepcopy(ours)
    opt_ours = make_optimizer(optimizer, ours.parameters(), 0.01)
    opt_ref = make_optimizer(optimizer, ref.parameters(), 0.01)
    loss, acc = train_epoch(ours, opt_ours, x, y, 16, torch.Generator().manual_seed(2), weight)

    # The same epoch with autograd: same shuffle, batches of 16 (the last one of 2).
    order = torch.randperm(50, generator=torch.Generator().manual_seed(2))
    logits_seen = []
    for start in range(0, 50, 16):
        idx = order[start : start + 16]
        logits = ref(x[idx])
        logits_seen.append(logits.detach())
        opt_ref.zero_grad()
        F.cross_entropy(logits, y[idx], weight=weight).backward()
        opt_ref.step()
    for p, q in zip(ours.parameters(), ref.parameters(), strict=True):
        torch.testing.assert_close(p, q, rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(p.grad, q.grad, rtol=1e-5, atol=1e-6)
    seen = torch.cat(logits_seen)
    assert loss == pytest.approx(float(F.cross_entropy(seen, y[order], weight=weight)), rel=1e-5)
    assert acc == pytest.approx(float((seen.argmax(1) == y[order]).double().mean()))


def test_refuses_other_networks() -> None:
    with pytest.raises(TypeError, match="MLP"):
        linear_layers(nn.Sequential(nn.Linear(3, 3), nn.Tanh(), nn.Linear(3, 2)))
