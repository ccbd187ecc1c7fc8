"""The adaptive policy (:class:`AdaptivePolicy`): onnxruntime runs the features, a small numpy
readout, learnt on-line by RLS, gives the classes.

How a model is split (docs/reference/node.md, "Learning from corrections"): the model file is not
split. Its graph returns, next to the probabilities, the readout's input (the *features*), and its
readout is two float32 initializers (a weight and a bias) that ``model.json``'s
``training.readout`` names, read from ``model.onnx`` by :mod:`aisra.onnx_tensors`:

- ``esn``: the features are the reservoir state (``state_out``, the step graph's second output);
  the readout ``W_out`` ``[units, classes]`` and ``b_out`` ``[classes]``, temperature included;
- ``mlp`` (exported by ``training.export`` since on-line adaptation came in): the features are
  the last hidden layer after its ReLU (output ``features``); the readout the output layer's
  Gemm, weight ``[classes, hidden]`` (``layout`` ``"out_in"``: Gemm ``transB``) and bias.

So ``probabilities = softmax([features, 1] · W)`` with ``W = [Wᵀ or W; b]`` (``[in, out]``),
which RLS learns in float64. The graph computes it either way: while the readout is the exported
one the model's own session runs; once adapted, a second session of the same graph with the two
initializers overridable (:func:`aisra.onnx_tensors.overridable`, built by the first
correction) is fed the float32 readout, so the probabilities are still the graph's softmax,
computed once, and a scan costs what it cost before. Saving writes the same graph with the two
initializers replaced (in their own layout), so the saved model gives the adapted probabilities
in onnxruntime, loadable anywhere unchanged; no pickle.

Learning: RLS (:mod:`aisra.rls`) on the logits with targets ``T · one-hot``: ``T`` is
``training.readout.target`` (an MLP's: its typical logit margin on the train split), else the
readout temperature (the ESN: the same least squares as on the unscaled ridge readout with
one-hot targets), else 1.

Safeguards (each off at 0; the node's defaults are the measured best, docs/reference/node.md):

- *rehearsal* (``replay``): the model's rehearsal buffer (:mod:`aisra.rehearsal`,
  ``rehearsal.npz`` beside the model) is in the least squares from the start, its targets the
  exported readout's logits (:meth:`aisra.rls.RLS.prime`: ``W`` stays, ``P`` shrinks along the
  training scans' directions), and after each correction ``replay`` of its scans, in turn, are
  fed to the RLS again, so the corrections do not overwrite what the model learnt;
- *acceptance* (``accept_every``): every ``accept_every`` corrections the block is judged
  against the readout before it: kept only if the block's corrections are better explained
  (a lower squared error to their targets, what RLS fits) and the share of the rehearsal
  buffer's scans that keep the exported class fell by at most ``tolerance`` over the block;
  otherwise ``W`` and ``P`` are restored to before the block (undone).
  :attr:`AdaptivePolicy.kept` and :attr:`AdaptivePolicy.undone` count the blocks.

The drift (``adapt_drift``, capped by ``max_drift``) of a model with a rehearsal buffer is
measured in its logits on the buffer's scans (:meth:`aisra.rls.RLS.measure_on`: the relative
change of the outputs on the training scans, the same measure for an ESN's and an MLP's
readout whatever the scale of their features and weights); without one, in the weights.

A model without such a readout (a history model; an MLP exported before, whose graph has no
features output) loads as a plain :class:`OnnxPolicy`; :func:`not_adaptable` says why.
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
from aisra.onnx_tensors import overridable, read_initializers, replace_initializers
from aisra.policy import OnnxPolicy
from aisra.rehearsal import Rehearsal, read_rehearsal, write_rehearsal
from aisra.rls import RLS, Update

ESN_READOUT = {"weights": "W_out", "bias": "b_out", "layout": "in_out"}
LAYOUTS = ("in_out", "out_in")
F32 = npt.NDArray[np.float32]


def _info(meta: ModelMeta) -> dict[str, Any] | None:
    info = meta.training.get("readout") if isinstance(meta.training, dict) else None
    return info if isinstance(info, dict) else None


def not_adaptable(meta: ModelMeta) -> str | None:
    """Why the model cannot adapt on line, or None when it can."""
    info = _info(meta)
    if meta.kind == "esn":
        return None
    if meta.kind == "mlp":
        keys = ("features", "weights", "bias")
        if info is None or not all(isinstance(info.get(k), str) for k in keys):
            return (
                "this MLP was exported before on-line adaptation (its graph has no features "
                "output, model.json no training.readout); export it again with aisra-train"
            )
        return None
    return f"a {meta.kind!r} model has no adaptable readout (esn and mlp models adapt)"


def readout_info(meta: ModelMeta) -> dict[str, Any] | None:
    """``{"features", "weights", "bias", "layout", "target"}`` of an adaptable model, else None
    (``features`` None for an ESN: its state is the features)."""
    if not_adaptable(meta) is not None:
        return None
    given = _info(meta) or {}
    base: dict[str, Any] = dict(ESN_READOUT) if meta.kind == "esn" else {"layout": "in_out"}
    out = base | given
    if meta.kind == "esn":
        out["features"] = None
    t = out.get("target", out.get("temperature", meta.training.get("temperature", 1.0)))
    out["target"] = float(t) if isinstance(t, int | float) and t > 0 else 1.0
    return out


def adaptable(meta: ModelMeta) -> bool:
    return readout_info(meta) is not None


def _softmax(z: npt.NDArray[np.floating[Any]]) -> F32:
    e = np.exp(z - z.max(axis=-1, keepdims=True))
    out: F32 = (e / e.sum(axis=-1, keepdims=True)).astype(np.float32)
    return out


class AdaptivePolicy(OnnxPolicy):
    """An :class:`OnnxPolicy` whose readout can be learned on line (see the module doc).

    :attr:`features` is ``[features, 1]`` (float64) of the last scan that gave finite ones
    (None otherwise), built only when asked for (learning); :meth:`learn` makes it an example of
    a class. The per-scan path keeps an ESN's float32 state as onnxruntime returned it (no copy)
    and an MLP's scan (its hidden layer is computed only when asked for); once adapted it feeds
    the contiguous float32 readout to the graph.
    """

    def __init__(
        self,
        model_dir: Path | str,
        providers: Sequence[str] | None = None,
        intra_op_threads: int = 0,
        *,
        forgetting: float = 1.0,
        alpha: float = 1.0,
        max_drift: float = math.inf,
        replay: int = 0,
        accept_every: int = 0,
        tolerance: float = 0.02,
    ) -> None:
        super().__init__(model_dir, providers, intra_op_threads)
        if replay < 0 or accept_every < 0 or not (0.0 <= tolerance <= 1.0):
            raise ValueError(
                f"replay and accept_every must be >= 0 and tolerance in [0, 1], got {replay}, "
                f"{accept_every}, {tolerance}"
            )
        onnx_path = self.model_dir / MODEL_ONNX
        reason = not_adaptable(self.meta)
        info = readout_info(self.meta)
        if reason is not None or info is None:
            raise ModelError(reason or "no adaptable readout", model_dir)
        if info["layout"] not in LAYOUTS:
            raise ModelError(
                f"training.readout.layout must be one of {', '.join(LAYOUTS)}, got "
                f"{info['layout']!r}",
                self.model_dir / "model.json",
            )
        if self.state is not None:
            units = int(self.state.shape[-1])
        else:
            shapes = {o.name: o.shape for o in self.session.get_outputs()}
            if info["features"] not in shapes:
                raise ModelError(
                    f"the graph has no features output {info['features']!r} "
                    "(model.json training.readout)",
                    onnx_path,
                )
            units = shapes[info["features"]][-1]
        self._features_out = [str(info["features"])]
        self.onnx_bytes = onnx_path.read_bytes()
        names = {info["weights"], info["bias"]}
        found = read_initializers(self.onnx_bytes, names)
        if set(found) != names:
            raise ModelError(
                f"model.onnx has no readout initializers {', '.join(sorted(names - set(found)))}",
                onnx_path,
            )
        w, b = found[info["weights"]], found[info["bias"]]
        if info["layout"] == "out_in":
            w = w.T
        n_classes = len(self.meta.classes)
        if w.shape != (units, n_classes) or b.shape != (n_classes,):
            raise ModelError(
                f"readout {list(w.shape)}/{list(b.shape)} does not fit {units} features and "
                f"{n_classes} classes",
                onnx_path,
            )
        self.info = info
        self.target = float(info["target"])
        self.rls = RLS(np.vstack([w, b[None, :]]), forgetting, alpha, max_drift)
        # Built by the first learn(), not at load (memory and start-up when not adapting).
        self._adapted_session: Any = None
        self._w_name, self._b_name = str(info["weights"]), str(info["bias"])
        self._row: F32 | None = None  # an MLP's last single scan, until its features are asked for
        self._z: F32 | None = None
        self._sync()
        self.corrections = dict.fromkeys(self.meta.classes, 0)
        self.adapted = False
        self.rehearsal: Rehearsal | None = read_rehearsal(self.model_dir, units, n_classes)
        self.replay = int(replay)
        self.accept_every = int(accept_every)
        self.tolerance = float(tolerance)
        self.kept = self.undone = 0
        self._reh_z: npt.NDArray[np.float64] | None = None
        if self.rehearsal is not None:
            r = self.rehearsal.features
            self._reh_z = np.hstack([r, np.ones((len(r), 1))])
            self._reh_target = self._reh_z @ self.rls.W0  # the exported readout's logits
            self._reh_class = self._reh_target.argmax(axis=1)
            self._reh_order = np.random.default_rng(0).permutation(len(r))
            self.rls.measure_on(self._reh_z)  # the drift: in the logits on the training scans
            if self.replay:
                self.rls.prime(self._reh_z)
        self._reh_next = 0
        self._block: list[tuple[npt.NDArray[np.float64], int]] = []
        self._checkpoint = self.rls.snapshot() if self.accept_every else None

    def rehearsal_agreement(self, w: npt.NDArray[np.float64] | None = None) -> float | None:
        """The share of the rehearsal scans whose class under the readout ``w`` (default: the
        current one) is the exported readout's; None without a buffer."""
        if self._reh_z is None:
            return None
        pred = (self._reh_z @ (self.rls.W if w is None else w)).argmax(axis=1)
        return float((pred == self._reh_class).mean())

    def _replay(self) -> None:
        if self._reh_z is None:
            return
        for _ in range(self.replay):
            i = int(self._reh_order[self._reh_next % len(self._reh_order)])
            self._reh_next += 1
            self.rls.update(self._reh_z[i], self._reh_target[i], replay=True)

    def _judge(self) -> None:
        """Keep the block of corrections, or undo it (see the module doc)."""
        assert self._checkpoint is not None
        z = np.stack([b[0] for b in self._block])
        y = np.array([b[1] for b in self._block])
        before, now = self._checkpoint[0], self.rls.W
        target = np.zeros((len(y), len(self.meta.classes)))
        target[np.arange(len(y)), y] = self.target
        better = ((z @ now - target) ** 2).sum() < ((z @ before - target) ** 2).sum()
        agree, was = self.rehearsal_agreement(), self.rehearsal_agreement(before)
        if better and (agree is None or was is None or agree >= was - self.tolerance - 1e-12):
            self.kept += 1
            self._checkpoint = self.rls.snapshot()
        else:
            self.undone += 1
            self.rls.restore(self._checkpoint)
            for _, c in self._block:
                self.corrections[self.meta.classes[c]] -= 1
            self.adapted = bool(np.any(self.rls.W != self.rls.W0))
        self._block.clear()

    def _build_adapted_session(self) -> None:
        """The same graph with the readout's initializers overridable: once adapted, the readout
        is fed to it and onnxruntime computes the probabilities (softmax once, in the graph)."""
        import onnxruntime as ort

        options = self._session_options
        options.log_severity_level = 3  # not the warning that the readout is not constant
        self._adapted_session = ort.InferenceSession(
            overridable(self.onnx_bytes, {self._w_name, self._b_name}),
            options,
            providers=self._session_providers,
        )

    def _sync(self) -> None:
        """The float32 readout fed to the graph, in the graph's own layout, contiguous."""
        w = self.rls.W[:-1]
        self._w_feed = np.ascontiguousarray(
            w.T if self.info["layout"] == "out_in" else w, dtype=np.float32
        )
        self._b_feed = np.ascontiguousarray(self.rls.W[-1], dtype=np.float32)

    @property
    def features(self) -> npt.NDArray[np.float64] | None:
        """``[features, 1]`` of the last scan that gave finite ones, else None.

        An ESN's are its state, which every step computes anyway; an MLP's hidden layer is
        fetched from the graph only here (when learning, after the command), on the last scan."""
        z = self._z
        if z is None and self._row is not None:
            row = np.ascontiguousarray(self._row, dtype=np.float32).reshape(1, -1)
            h = self.session.run(self._features_out, {self._input: row})[0]
            self._row = None
            if np.isfinite(h).all():
                z = self._z = h[0]
        if z is None:
            return None
        out = np.empty(z.shape[-1] + 1)
        out[:-1] = z
        out[-1] = 1.0
        return out

    def _run(self, outputs: list[str], feed: dict[str, npt.NDArray[np.float32]]) -> list[Any]:
        if not self.adapted:
            result: list[Any] = self.session.run(outputs, feed)
            return result
        feed[self._w_name] = self._w_feed
        feed[self._b_name] = self._b_feed
        result = self._adapted_session.run(outputs, feed)
        return result

    def step_proba(self, x: npt.NDArray[np.float32]) -> F32:
        st = self.state
        if st is None:
            return self.predict_proba(x)[0]
        before = st.value
        probs = super().step_proba(x)
        # The state is the features; it did not advance when the output was not finite.
        self._z = None if st.value is before else st.value[0]
        return probs

    def predict_proba(self, x: npt.NDArray[np.float32]) -> F32:
        probs = super().predict_proba(x)
        if self.state is None:  # the scan is kept (not copied: a caller's new array per scan)
            self._z = None
            self._row = x if x.size == self.meta.beams else None
        return probs

    def readout_proba(self, features: npt.NDArray[np.float64]) -> F32:
        """The readout (float64) on ``[features, 1]`` rows."""
        return _softmax(features @ self.rls.W)

    def learn(self, class_index: int, features: npt.NDArray[np.float64] | None = None) -> Update:
        """One correction: the features (default: the last scan's) are an example of the class."""
        z = self.features if features is None else features
        if z is None:
            raise ValueError("no features to learn from (no step yet, or it gave none)")
        if self._adapted_session is None:  # first: should it fail, nothing has changed
            self._build_adapted_session()
        target = np.zeros(len(self.meta.classes))
        target[class_index] = self.target
        result = self.rls.update(z, target)
        if result.accepted:
            self._replay()
            self.adapted = True
            self.corrections[self.meta.classes[class_index]] += 1
            if self.accept_every:
                self._block.append((z, class_index))
                if len(self._block) >= self.accept_every:
                    self._judge()
            self._sync()
        return result

    def revert(self) -> None:
        """The exported readout again (the graph's own probabilities)."""
        self.rls.revert()
        if self._reh_z is not None and self.replay:
            self.rls.prime(self._reh_z)
        self._sync()
        self.adapted = False
        self.corrections = dict.fromkeys(self.meta.classes, 0)
        self._block.clear()
        self._checkpoint = self.rls.snapshot() if self.accept_every else None

    def configure(self, forgetting: float, max_drift: float) -> None:
        self.rls.forgetting = float(forgetting)
        self.rls.max_drift = float(max_drift)

    def adapted_onnx(self) -> bytes:
        w = self.rls.W[:-1].astype(np.float32)
        if self.info["layout"] == "out_in":
            w = np.ascontiguousarray(w.T)
        return replace_initializers(
            self.onnx_bytes, {self.info["weights"]: w, self.info["bias"]: self.rls.W[-1]}
        )

    def save(self, out_dir: Path | str, extra: dict[str, Any] | None = None) -> ModelMeta:
        """Write the adapted model (model.onnx + model.json) to ``out_dir`` with its provenance."""
        provenance = {
            "parent_sha256": self.meta.onnx_sha256,
            "parent_model_dir": str(self.model_dir),
            "corrections": dict(self.corrections),
            "updates": self.rls.updates,
            "refused": self.rls.refused,
            "replay": self.replay,
            "replayed": self.rls.replayed,
            "accept_every": self.accept_every,
            "tolerance": self.tolerance,
            "kept": self.kept,
            "undone": self.undone,
            "rehearsal_agreement": self.rehearsal_agreement(),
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
        written = write_artifact(out_dir, self.adapted_onnx(), meta)
        if self.rehearsal is not None:  # the same features: the adapted model adapts on with it
            write_rehearsal(out_dir, self.rehearsal.features, self.rehearsal.labels)
        return written

    def features_of(self, rows: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]:
        """The readout's input (without the 1) for preprocessed scans ``rows`` ``[n, beams]``:
        an MLP's hidden layer, in one batch; an ESN's state, the rows stepped in order from a
        fresh state (one recording)."""
        x = np.ascontiguousarray(rows, dtype=np.float32)
        if self.state is None:
            h = self.session.run(self._features_out, {self._input: x})[0]
            return np.asarray(h, dtype=np.float64)
        self.reset_state()
        out = np.empty((len(x), self.rls.inputs - 1))
        for i, row in enumerate(x):
            self.step_proba(row)
            z = self.features
            out[i] = np.nan if z is None else z[:-1]
        self.reset_state()
        return out


def class_of_command(
    linear: float, angular: float, table: npt.NDArray[np.float64], scale: Iterable[float]
) -> int:
    """The class whose command (a row of the controller's velocity table) is nearest to
    ``(linear, angular)``, each axis divided by ``scale`` (the clamps ``max_linear``,
    ``max_angular``)."""
    s = np.maximum(np.asarray(list(scale), dtype=np.float64), 1e-9)
    d = (((table - np.array([linear, angular])) / s) ** 2).sum(axis=1)
    return int(d.argmin())


__all__ = [
    "AdaptivePolicy",
    "adaptable",
    "class_of_command",
    "not_adaptable",
    "readout_info",
]
