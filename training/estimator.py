"""A scikit-learn classifier around the study's PyTorch MLP, with a fast in-memory CPU loop.

The epochs run in ``training.loop.train_epoch`` (tensors in memory, batches as slices of a
shuffled copy, the backward pass written out). A ``torch.Generator`` seeded from ``seed`` drives
the weight init, the shuffles and the validation split, and ``n_threads`` fixes torch's intra-op
threads during ``fit``/``predict``: the same parameters give the same weights, in this process, a
joblib worker or a Dask worker.
"""

from __future__ import annotations

import contextlib
import copy
import math
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
import torch.nn.functional as F
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.model_selection import GroupShuffleSplit
from sklearn.utils.class_weight import compute_class_weight
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data
from torch import nn

from data_tools.progress import progress_bar
from training.loop import train_epoch
from training.nets import MLP
from training.params import OPTIMIZERS, PARAM_RULES, check_param

# Keras' default learning rates for the study's optimizer names.
DEFAULT_LEARNING_RATES = {"adam": 1e-3, "rmsprop": 1e-3, "sgd": 1e-2}
STUDY_HIDDEN = (184, 184)
_PREDICT_CHUNK = 65536


@contextlib.contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run with ``n`` intra-op threads (``None``: leave torch's setting), then restore it."""
    if n is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(max(1, int(n)))
    try:
        yield
    finally:
        torch.set_num_threads(before)


def make_optimizer(name: str, params: Any, lr: float) -> torch.optim.Optimizer:
    """The optimizer by its Keras name (Keras' epsilon and rho); fused kernels where torch has."""
    if name == "adam":
        return torch.optim.Adam(params, lr=lr, eps=1e-7, fused=True)
    if name == "rmsprop":
        return torch.optim.RMSprop(params, lr=lr, alpha=0.9, eps=1e-7, foreach=True)
    if name == "sgd":
        return torch.optim.SGD(params, lr=lr, fused=True)
    raise ValueError(f"unknown optimizer {name!r}; choose from {', '.join(OPTIMIZERS)}")


def evaluate_logits(model: nn.Module, x: torch.Tensor) -> torch.Tensor:
    model.eval()
    with torch.inference_mode():
        parts = [model(x[i : i + _PREDICT_CHUNK]) for i in range(0, x.shape[0], _PREDICT_CHUNK)]
    return torch.cat(parts) if parts else torch.zeros((0, 0))


def _validation_split(
    y: npt.NDArray[np.int64], fraction: float, seed: int
) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """A stratified (train, validation) split of row indices; each class keeps a training row."""
    rng = np.random.default_rng(seed)
    train_idx: list[npt.NDArray[np.intp]] = []
    val_idx: list[npt.NDArray[np.intp]] = []
    for k in np.unique(y):
        rows = rng.permutation(np.flatnonzero(y == k))
        n_val = min(len(rows) - 1, math.floor(len(rows) * fraction + 0.5))
        val_idx.append(rows[:n_val])
        train_idx.append(rows[n_val:])
    return np.sort(np.concatenate(train_idx)), np.sort(np.concatenate(val_idx))


BLOCK_SPLIT_TRIES = 20


def _block_validation_split(
    y: npt.NDArray[np.int64], groups: npt.NDArray[np.int64], fraction: float, seed: int
) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """Whole blocks held out for validation: scikit-learn's ``GroupShuffleSplit`` with the block
    as the group, ``fraction`` of the blocks (rounded up), seeded. Of up to
    :data:`BLOCK_SPLIT_TRIES` draws the first that leaves every class a training row is taken
    (else the one that leaves the most classes). Needs at least two blocks."""
    n_classes = len(np.unique(y))
    splitter = GroupShuffleSplit(
        n_splits=BLOCK_SPLIT_TRIES, test_size=fraction, random_state=int(seed)
    )
    best: tuple[int, npt.NDArray[np.intp], npt.NDArray[np.intp]] | None = None
    for fit_rows, val_rows in splitter.split(y, y, groups):
        kept = len(np.unique(y[fit_rows]))
        if best is None or kept > best[0]:
            best = (kept, fit_rows, val_rows)
        if kept == n_classes:
            break
    assert best is not None
    return np.sort(best[1]), np.sort(best[2])


def validation_split(
    y: npt.NDArray[np.int64], fraction: float, seed: int, groups: Any = None
) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp], dict[str, Any]]:
    """The (train, validation) rows of a fit and how they were drawn (``validation_``).

    Without ``groups``: a stratified slice of the rows (``kind`` ``"stratified"``). With
    ``groups`` (the time block of each row) and at least two blocks: whole blocks
    (``kind`` ``"blocks"``), so no validation row has a training neighbour from its own block.
    ``fraction`` 0 gives no validation rows (``kind`` ``"none"``).
    """
    if fraction <= 0.0:
        empty = np.zeros(0, dtype=np.intp)
        return np.arange(len(y), dtype=np.intp), empty, {"kind": "none", "rows": 0}
    if groups is not None:
        g = np.asarray(groups)
        if g.shape != y.shape:
            raise ValueError(f"groups has {g.shape[0]} rows, the labels {len(y)}")
        n_blocks = len(np.unique(g))
        if n_blocks >= 2:
            fit_rows, val_rows = _block_validation_split(y, g, fraction, seed)
            info = {
                "kind": "blocks",
                "blocks": len(np.unique(g[val_rows])),
                "of_blocks": n_blocks,
                "rows": len(val_rows),
            }
            return fit_rows, val_rows, info
    fit_rows, val_rows = _validation_split(y, fraction, seed)
    info = {"kind": "stratified", "rows": len(val_rows)}
    if groups is not None:
        info["note"] = "one block only: stratified rows instead of whole blocks"
    return fit_rows, val_rows, info


class MLPClassifier(ClassifierMixin, BaseEstimator):
    """The study's MLP (beams → 184 → 184 → classes, ReLU, softmax, cross-entropy) as an estimator.

    Parameters are the study's grid names: ``epochs``, ``init`` (``glorot_uniform``, ``uniform``,
    ``normal``), ``optimizer`` (``adam``, ``rmsprop``, ``sgd``), ``batch_size``; plus ``hidden``,
    ``learning_rate`` (``None``: Keras' default for the optimizer), ``class_weight``
    (``None``, ``"balanced"`` or ``{class: weight}``), ``patience`` (early stopping on the
    validation loss, restoring the best epoch's weights), ``validation_fraction`` (the share of
    the training rows held out for validation: a stratified slice, or whole blocks when ``fit`` is
    given ``groups``; 0.1 when ``patience`` is set and this is 0), ``seed``, ``n_threads`` and
    ``verbose`` (an epoch progress bar on stderr).

    Fitted attributes: ``classes_``, ``n_features_in_``, ``model_`` (the ``training.nets.MLP``),
    ``history_`` (per-epoch ``loss``, ``accuracy`` and, with a validation slice, ``val_loss``,
    ``val_accuracy``), ``n_iter_`` (epochs run), ``best_epoch_`` and ``validation_`` (how the
    validation rows were drawn: ``kind`` ``"stratified"``, ``"blocks"`` or ``"none"``, ``rows``,
    and for blocks ``blocks`` of ``of_blocks``).
    """

    def __init__(
        self,
        hidden: Sequence[int] = STUDY_HIDDEN,
        init: str = "glorot_uniform",
        optimizer: str = "adam",
        learning_rate: float | None = None,
        batch_size: int = 64,
        epochs: int = 200,
        class_weight: str | dict[Any, float] | None = None,
        patience: int | None = None,
        validation_fraction: float = 0.0,
        seed: int = 0,
        n_threads: int | None = 1,
        verbose: bool = False,
    ) -> None:
        self.hidden = hidden
        self.init = init
        self.optimizer = optimizer
        self.learning_rate = learning_rate
        self.batch_size = batch_size
        self.epochs = epochs
        self.class_weight = class_weight
        self.patience = patience
        self.validation_fraction = validation_fraction
        self.seed = seed
        self.n_threads = n_threads
        self.verbose = verbose

    def _check_params(self) -> None:
        """The parameters through ``training.params.check_param``; ``ValueError`` if bad."""
        for key in PARAM_RULES:
            value = getattr(self, key)
            if key == "class_weight" and isinstance(value, dict):
                continue  # scikit-learn's {class: weight} works here too (not in grid files)
            check_param(key, value)

    def fit(self, X: Any, y: Any, groups: Any = None) -> MLPClassifier:
        """Fit on ``X, y``. ``groups`` (each row's time block, as ``aisra-extract --split
        blocks`` writes it) makes the validation slice whole blocks (:func:`validation_split`)."""
        self._check_params()
        X, y = validate_data(self, X, y, dtype=np.float32, ensure_min_samples=2)
        check_classification_targets(y)
        self.classes_, codes = np.unique(y, return_inverse=True)
        if len(self.classes_) < 2:
            raise ValueError("the training labels hold one class only; a classifier needs two")
        codes = codes.astype(np.int64)
        fraction = self.validation_fraction
        if self.patience is not None and fraction == 0.0:
            fraction = 0.1
        fit_rows, val_rows, self.validation_ = validation_split(codes, fraction, self.seed, groups)
        generator = torch.Generator().manual_seed(int(self.seed))
        with torch_threads(self.n_threads):
            self._fit_rows(X, codes, fit_rows, val_rows, generator)
        return self

    def _fit_rows(
        self,
        X: npt.NDArray[np.float32],
        codes: npt.NDArray[np.int64],
        fit_rows: npt.NDArray[np.intp],
        val_rows: npt.NDArray[np.intp],
        generator: torch.Generator,
    ) -> None:
        n_classes = len(self.classes_)
        xt = torch.from_numpy(np.ascontiguousarray(X[fit_rows]))
        yt = torch.from_numpy(codes[fit_rows])
        xv = torch.from_numpy(np.ascontiguousarray(X[val_rows]))
        yv = torch.from_numpy(codes[val_rows])
        weight = None
        if self.class_weight is not None:
            w = compute_class_weight(
                self.class_weight, classes=self.classes_, y=self.classes_[codes[fit_rows]]
            )
            weight = torch.as_tensor(w, dtype=torch.float32)
        model = MLP(X.shape[1], [int(h) for h in self.hidden], n_classes, self.init, generator)
        lr = self.learning_rate or DEFAULT_LEARNING_RATES[self.optimizer]
        opt = make_optimizer(self.optimizer, model.parameters(), lr)
        history: dict[str, list[float]] = {"loss": [], "accuracy": []}
        if len(val_rows):
            history |= {"val_loss": [], "val_accuracy": []}
        patience = int(self.patience or 0)
        stopping = patience > 0 and len(val_rows) > 0  # no validation rows to spare: no stop
        best = (math.inf, 0, copy.deepcopy(model.state_dict()))
        epochs = range(int(self.epochs))
        bar = progress_bar(int(self.epochs), "epochs", unit="epoch") if self.verbose else None
        for epoch in epochs:
            loss, acc = train_epoch(model, opt, xt, yt, int(self.batch_size), generator, weight)
            history["loss"].append(loss)
            history["accuracy"].append(acc)
            if len(val_rows):
                logits = evaluate_logits(model, xv)
                val_loss = float(F.cross_entropy(logits, yv, weight=weight))
                history["val_loss"].append(val_loss)
                history["val_accuracy"].append(float((logits.argmax(1) == yv).float().mean()))
                if stopping and val_loss < best[0]:
                    best = (val_loss, epoch, copy.deepcopy(model.state_dict()))
            if bar is not None:
                bar.update()
                bar.set_postfix(loss=f"{loss:.4f}", acc=f"{acc:.3f}")
            if stopping and epoch - best[1] >= patience:
                break
        if bar is not None:
            bar.close()
        self.n_iter_ = len(history["loss"])
        if stopping:
            model.load_state_dict(best[2])
            self.best_epoch_ = best[1] + 1
        else:
            self.best_epoch_ = self.n_iter_
        model.eval()
        self.model_ = model
        self.history_ = history

    def predict_proba(self, X: Any) -> npt.NDArray[np.float64]:
        check_is_fitted(self, "model_")
        X = validate_data(self, X, dtype=np.float32, reset=False)
        with torch_threads(self.n_threads):
            logits = evaluate_logits(self.model_, torch.from_numpy(np.ascontiguousarray(X)))
            probs = torch.softmax(logits.double(), dim=1)  # rows sum to 1 in float64
        result: npt.NDArray[np.float64] = probs.numpy()
        return result

    def predict(self, X: Any) -> npt.NDArray[Any]:
        proba = self.predict_proba(X)
        result: npt.NDArray[Any] = self.classes_[proba.argmax(axis=1)]
        return result


__all__ = [
    "DEFAULT_LEARNING_RATES",
    "OPTIMIZERS",
    "STUDY_HIDDEN",
    "MLPClassifier",
    "make_optimizer",
    "torch_threads",
    "train_epoch",
    "validation_split",
]
