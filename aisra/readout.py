"""The adaptable readout: onnxruntime runs the features, a small numpy readout gives the classes.

How a model is split (docs/node.md, "Learning from corrections"): the model file is not split.
An ESN's step graph already returns its reservoir state (``state_out``), which is the readout's
input, and its readout is two float32 initializers, ``W_out`` ``[units, classes]`` and ``b_out``
``[classes]`` (temperature included), read from ``model.onnx`` by :mod:`aisra.onnx_tensors`.
So ``probabilities = softmax([state_out, 1] · W)`` with ``W = [W_out; b_out]``; while the
readout is the exported one the graph's own probabilities are used, once adapted the numpy
readout's. Saving writes the same graph with ``W_out``/``b_out`` replaced, so the saved model
gives the adapted probabilities in onnxruntime, loadable anywhere unchanged; no pickle.

Learning: RLS (:mod:`aisra.rls`) on the temperature-scaled logits with targets
``T · one-hot`` (``T`` the readout temperature from ``model.json``, else 1), which is the same
least squares as on the unscaled ridge readout with one-hot targets.

Kinds: ``esn`` only. An MLP's last hidden layer would need the exporter to return it as a second
output; a history model likewise. :func:`adaptable` says whether a model can adapt.
"""

from __future__ import annotations

import datetime as dt
import math
from collections.abc import Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.artifact import MODEL_ONNX, ModelMeta, write_artifact
from aisra.errors import ModelError
from aisra.onnx_tensors import read_initializers, replace_initializers
from aisra.policy import OnnxPolicy
from aisra.rls import RLS, Update

DEFAULT_READOUT = {"weights": "W_out", "bias": "b_out"}


def readout_info(meta: ModelMeta) -> dict[str, Any] | None:
    """``{"weights", "bias", "temperature"}`` of an adaptable model, else None."""
    if meta.kind != "esn":
        return None
    info = meta.training.get("readout") if isinstance(meta.training, dict) else None
    out: dict[str, Any] = dict(DEFAULT_READOUT) | (info if isinstance(info, dict) else {})
    t = out.get("temperature", meta.training.get("temperature", 1.0))
    out["temperature"] = float(t) if isinstance(t, int | float) and t > 0 else 1.0
    return out


def adaptable(meta: ModelMeta) -> bool:
    return readout_info(meta) is not None


def _softmax(z: npt.NDArray[np.float64]) -> npt.NDArray[np.float32]:
    e = np.exp(z - z.max())
    out: npt.NDArray[np.float32] = (e / e.sum()).astype(np.float32)
    return out


class AdaptivePolicy(OnnxPolicy):
    """An :class:`OnnxPolicy` whose ESN readout can be learned on line (see the module doc).

    :attr:`features` is ``[state, 1]`` after the last :meth:`step_proba` that advanced the state
    (None otherwise); :meth:`learn` makes it an example of a class.
    """

    def __init__(
        self,
        model_dir: Path | str,
        providers: Sequence[str] | None = None,
        intra_op_threads: int = 0,
        *,
        forgetting: float = 0.999,
        alpha: float = 1.0,
        max_drift: float = math.inf,
    ) -> None:
        super().__init__(model_dir, providers, intra_op_threads)
        info = readout_info(self.meta)
        if info is None:
            raise ModelError(f"a {self.meta.kind!r} model has no adaptable readout", model_dir)
        self.onnx_bytes = (self.model_dir / MODEL_ONNX).read_bytes()
        names = {info["weights"], info["bias"]}
        found = read_initializers(self.onnx_bytes, names)
        if set(found) != names:
            raise ModelError(
                f"model.onnx has no readout initializers {', '.join(sorted(names - set(found)))}",
                self.model_dir / MODEL_ONNX,
            )
        w, b = found[info["weights"]], found[info["bias"]]
        n_classes = len(self.meta.classes)
        assert self.state is not None
        units = self.state.shape[-1]
        if w.shape != (units, n_classes) or b.shape != (n_classes,):
            raise ModelError(
                f"readout {list(w.shape)}/{list(b.shape)} does not fit {units} units and "
                f"{n_classes} classes",
                self.model_dir / MODEL_ONNX,
            )
        self.info = info
        self.temperature = float(info["temperature"])
        self.rls = RLS(np.vstack([w, b[None, :]]), forgetting, alpha, max_drift)
        self._state: npt.NDArray[np.float32] | None = None
        self._sync()
        self.corrections = dict.fromkeys(self.meta.classes, 0)
        self.adapted = False

    def _sync(self) -> None:
        """The float32 copy of the readout that the per-scan path multiplies with."""
        self._w32 = np.ascontiguousarray(self.rls.W[:-1], dtype=np.float32)
        self._b32 = self.rls.W[-1].astype(np.float32)

    @property
    def features(self) -> npt.NDArray[np.float64] | None:
        """``[state, 1]`` after the last step that advanced the state, else None."""
        if self._state is None:
            return None
        return np.r_[self._state.reshape(-1).astype(np.float64), 1.0]

    def step_proba(self, x: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        assert self.state is not None
        before = self.state.value
        probs = super().step_proba(x)
        if self.state.value is before:  # the state did not advance (non-finite output)
            self._state = None
            return probs
        self._state = self.state.value  # a new array each step: keeping it is safe
        if not self.adapted:
            return probs
        z = self._state[0] @ self._w32 + self._b32
        e = np.exp(z - z.max())
        out: npt.NDArray[np.float32] = e / e.sum()
        return out

    def readout_proba(self, features: npt.NDArray[np.float64]) -> npt.NDArray[np.float32]:
        return _softmax(features @ self.rls.W)

    def learn(self, class_index: int, features: npt.NDArray[np.float64] | None = None) -> Update:
        """One correction: the features (default: the last step's) are an example of the class."""
        z = self.features if features is None else features
        if z is None:
            raise ValueError("no features to learn from (no step yet, or it gave none)")
        target = np.zeros(len(self.meta.classes))
        target[class_index] = self.temperature
        result = self.rls.update(z, target)
        if result.accepted:
            self._sync()
            self.adapted = True
            self.corrections[self.meta.classes[class_index]] += 1
        return result

    def revert(self) -> None:
        """The exported readout again (the graph's own probabilities)."""
        self.rls.revert()
        self._sync()
        self.adapted = False
        self.corrections = dict.fromkeys(self.meta.classes, 0)

    def configure(self, forgetting: float, max_drift: float) -> None:
        self.rls.forgetting = float(forgetting)
        self.rls.max_drift = float(max_drift)

    def adapted_onnx(self) -> bytes:
        w = self.rls.W
        return replace_initializers(
            self.onnx_bytes,
            {self.info["weights"]: w[:-1].astype(np.float32), self.info["bias"]: w[-1]},
        )

    def save(self, out_dir: Path | str, extra: dict[str, Any] | None = None) -> ModelMeta:
        """Write the adapted model (model.onnx + model.json) to ``out_dir`` with its provenance."""
        provenance = {
            "parent_sha256": self.meta.onnx_sha256,
            "parent_model_dir": str(self.model_dir),
            "corrections": dict(self.corrections),
            "updates": self.rls.updates,
            "refused": self.rls.refused,
            "forgetting": self.rls.forgetting,
            "alpha": self.rls.alpha,
            "max_drift": self.rls.max_drift if math.isfinite(self.rls.max_drift) else None,
            "drift": self.rls.drift,
            "time": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        } | (extra or {})
        history = list(self.meta.training.get("adaptations", []))
        training = dict(self.meta.training) | {
            "adapted": provenance,
            "adaptations": [*history, provenance],
        }
        meta = replace(self.meta, training=training, created=str(provenance["time"]))
        return write_artifact(out_dir, self.adapted_onnx(), meta)


def class_of_command(
    linear: float, angular: float, table: npt.NDArray[np.float64], scale: Iterable[float]
) -> int:
    """The class whose command (a row of the controller's velocity table) is nearest to
    ``(linear, angular)``, each axis divided by ``scale`` (the clamps ``max_linear``,
    ``max_angular``)."""
    s = np.maximum(np.asarray(list(scale), dtype=np.float64), 1e-9)
    d = (((table - np.array([linear, angular])) / s) ** 2).sum(axis=1)
    return int(d.argmin())


__all__ = ["AdaptivePolicy", "adaptable", "class_of_command", "readout_info"]
