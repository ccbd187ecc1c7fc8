"""A trained model ready to drive: the checked artifact, its onnxruntime session and scan path.

This is the path from a raw LaserScan to class probabilities that the ROS node, the simulator and
the latency benchmark all use.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.artifact import STATEFUL_KINDS, ModelMeta, TrainingLaser, check_artifact
from aisra.errors import ModelError
from aisra.scan import Preprocessed, ScanGeometry, preprocess_scan, valid_returns


class StepState:
    """The memory of a stateful model between scans, as ``model.json``'s ``state`` describes it.

    ``init`` ``"zeros"`` (the ESN: its reservoir state starts at 0) or ``"repeat_scan"`` (the
    history model: its window of previous scans starts as the first scan repeated). After
    :meth:`reset` the next step starts from the initial state; :meth:`commit` keeps a step's
    new state.
    """

    def __init__(self, input: str, output: str, shape: list[int], init: str, reset_gap: float):
        self.input = input
        self.output = output
        self.shape = tuple(shape)
        self.init = init
        self.reset_gap = float(reset_gap)
        self.value = np.zeros(self.shape, dtype=np.float32)
        self.fresh = True

    @classmethod
    def for_model(
        cls, meta: ModelMeta, inputs: Sequence[object], outputs: Sequence[object], path: Path
    ) -> StepState | None:
        if meta.kind not in STATEFUL_KINDS:
            return None
        assert meta.state is not None  # ModelMeta.validate checked it
        st = cls(**{k: meta.state[k] for k in ("input", "output", "shape", "init", "reset_gap")})
        names = {getattr(i, "name", None): getattr(i, "shape", None) for i in inputs}
        out_names = [getattr(o, "name", None) for o in outputs]
        if st.input not in names or st.output not in out_names or len(outputs) != 2:
            raise ModelError(
                f"a {meta.kind} model's graph needs input {st.input!r} and outputs "
                f"(probabilities, {st.output!r})",
                path,
            )
        if list(names[st.input] or []) != list(st.shape):
            raise ModelError(
                f"the graph's state input has shape {names[st.input]}, model.json says "
                f"{list(st.shape)}",
                path,
            )
        return st

    def reset(self) -> None:
        self.fresh = True

    def current(self, row: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """The state to feed with ``row`` (the initial state right after a reset)."""
        if self.fresh:
            if self.init == "repeat_scan":
                self.value = np.ascontiguousarray(
                    np.broadcast_to(row.reshape(1, 1, -1), self.shape), dtype=np.float32
                )
            else:
                self.value = np.zeros(self.shape, dtype=np.float32)
        return self.value

    def commit(self, new: npt.NDArray[np.float32]) -> None:
        self.value = new
        self.fresh = False

    def outputs(self, probabilities: str) -> list[str]:
        return [probabilities, self.output]

    def save(self) -> tuple[npt.NDArray[np.float32], bool]:
        return self.value.copy(), self.fresh

    def restore(self, saved: tuple[npt.NDArray[np.float32], bool]) -> None:
        self.value, self.fresh = saved[0].copy(), saved[1]


class OnnxPolicy:
    """Load ``model_dir`` (``model.onnx`` + ``model.json``), check it, and run it.

    ``providers`` are onnxruntime execution providers in order of preference (default CPU);
    ``intra_op_threads`` sets onnxruntime's intra-op thread count (0 = its default).
    """

    def __init__(
        self,
        model_dir: Path | str,
        providers: Sequence[str] | None = None,
        intra_op_threads: int = 0,
    ) -> None:
        import onnxruntime as ort

        self.model_dir = Path(model_dir)
        self.meta: ModelMeta
        self.meta, onnx_path = check_artifact(self.model_dir)
        # The training laser (None for a model.json without one) and the last scan geometry
        # mapped onto it.
        self.laser = TrainingLaser.from_meta(self.meta.laser) if self.meta.laser else None
        self._onto_from: ScanGeometry | None = None
        self._onto_to: ScanGeometry | None = None
        options = ort.SessionOptions()
        options.intra_op_num_threads = intra_op_threads
        if intra_op_threads == 1:
            options.inter_op_num_threads = 1
            options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        available = ort.get_available_providers()
        wanted = list(providers) if providers else ["CPUExecutionProvider"]
        unknown = [p for p in wanted if p not in available]
        if unknown:
            raise ModelError(
                f"onnxruntime has no provider {', '.join(unknown)} "
                f"(available: {', '.join(available)})",
                onnx_path,
            )
        self._session_options, self._session_providers = options, wanted
        try:
            self.session = ort.InferenceSession(str(onnx_path), options, providers=wanted)
        except Exception as e:  # onnxruntime raises its own exception types for corrupt files
            raise ModelError(
                f"onnxruntime cannot load it: {str(e).splitlines()[0]}", onnx_path
            ) from None
        inputs = self.session.get_inputs()
        outputs = self.session.get_outputs()
        self.state = StepState.for_model(self.meta, inputs, outputs, onnx_path)
        if self.state is not None:
            inputs = [i for i in inputs if i.name != self.state.input]
        if len(inputs) != 1 or len(outputs) < 1:
            raise ModelError("the graph must have one input and a probabilities output", onnx_path)
        width = inputs[0].shape[-1]
        if width != self.meta.beams:
            raise ModelError(
                f"the graph's input width {width} does not match model.json's beams "
                f"{self.meta.beams}",
                onnx_path,
            )
        n_out = outputs[0].shape[-1]
        if isinstance(n_out, int) and n_out != len(self.meta.classes):
            raise ModelError(
                f"the graph has {n_out} outputs but model.json names {len(self.meta.classes)} "
                "classes",
                onnx_path,
            )
        self.providers: list[str] = self.session.get_providers()
        self._input = inputs[0].name
        self._outputs = [outputs[0].name]

    @property
    def classes(self) -> list[str]:
        return self.meta.classes

    # -- models with memory (model.json kind "history" or "esn") ----------------------------

    @property
    def stateful(self) -> bool:
        """Whether the model carries a state from scan to scan (see :class:`StepState`)."""
        return self.state is not None

    def reset_state(self) -> None:
        """Start the memory afresh (before the next :meth:`step_proba`); a no-op if stateless."""
        if self.state is not None:
            self.state.reset()

    def step_proba(self, x: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Probabilities ``(classes,)`` for one preprocessed scan, advancing the state.

        A stateless model is :meth:`predict_proba` of the one row. A stateful one runs the step
        graph on the scan and the state; the new state is kept only if the probabilities are
        finite (a scan that gives none does not advance the memory).
        """
        if self.state is None:
            return self.predict_proba(x)[0]
        row = np.ascontiguousarray(x, dtype=np.float32).reshape(1, self.meta.beams)
        st = self.state
        feed = {self._input: row, st.input: st.current(row)}
        probs, new = self._run(st.outputs(self._outputs[0]), feed)
        out: npt.NDArray[np.float32] = probs[0]
        if np.isfinite(out).all() and np.isfinite(new).all():
            st.commit(new)
        return out

    def preprocess(self, ranges: npt.ArrayLike, geometry: ScanGeometry) -> Preprocessed:
        """The shared preprocessing with this model's beams and invalid value, on the laser it
        was trained on (:meth:`aisra.artifact.TrainingLaser.onto`: a laser that reaches further
        is cut to its reach). ``invalid`` and ``valid`` are of this laser's own returns."""
        onto = self._onto_to
        if geometry is not self._onto_from or onto is None:  # callers keep one geometry object
            onto = self.laser.onto(geometry) if self.laser else geometry
            self._onto_from, self._onto_to = geometry, onto
        meta = self.meta
        pre = preprocess_scan(ranges, onto, beams=meta.beams, invalid_value=meta.invalid_value)
        if onto is geometry:
            return pre
        valid = valid_returns(np.asarray(ranges, dtype=np.float32), geometry)
        invalid = geometry.count - np.count_nonzero(valid, axis=-1)
        return Preprocessed(pre.ranges, np.asarray(invalid, dtype=np.int64), valid)

    def predict_proba(self, x: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Class probabilities for preprocessed ranges, shape ``(n, beams)`` → ``(n, classes)``.

        A stateful model runs its rows as one sequence from a fresh state (its own state, used
        by :meth:`step_proba`, is left as it was).
        """
        if self.state is not None:
            saved = self.state.save()
            self.state.reset()
            rows = np.asarray(x, dtype=np.float32).reshape(-1, self.meta.beams)
            result = (
                np.stack([self.step_proba(r) for r in rows])
                if len(rows)
                else np.zeros((0, len(self.meta.classes)), dtype=np.float32)
            )
            self.state.restore(saved)
            return result
        x2 = np.ascontiguousarray(x, dtype=np.float32).reshape(-1, self.meta.beams)
        out: npt.NDArray[np.float32] = self._run(self._outputs, {self._input: x2})[0]
        return out

    def _run(self, outputs: list[str], feed: dict[str, npt.NDArray[np.float32]]) -> list[Any]:
        """One onnxruntime run (a subclass may feed more, see :mod:`aisra.adaptive_policy`)."""
        result: list[Any] = self.session.run(outputs, feed)
        return result

    def predict_scan(
        self, ranges: npt.ArrayLike, geometry: ScanGeometry
    ) -> tuple[int, npt.NDArray[np.float32], Preprocessed]:
        """Preprocess one raw scan and run the model: (class index, probabilities, preprocessed)."""
        pre = self.preprocess(ranges, geometry)
        probs = self.predict_proba(pre.ranges)[0]
        return int(probs.argmax()), probs, pre
