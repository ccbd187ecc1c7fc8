"""A trained model ready to drive: the checked artifact, its onnxruntime session and scan path.

This is the path from a raw LaserScan to class probabilities that the ROS node, the simulator and
the latency benchmark all use.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from aisra.artifact import ModelMeta, check_artifact
from aisra.errors import ModelError
from aisra.scan import Preprocessed, ScanGeometry, preprocess_scan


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
        try:
            self.session = ort.InferenceSession(str(onnx_path), options, providers=wanted)
        except Exception as e:  # onnxruntime raises its own exception types for corrupt files
            raise ModelError(
                f"onnxruntime cannot load it: {str(e).splitlines()[0]}", onnx_path
            ) from None
        inputs = self.session.get_inputs()
        outputs = self.session.get_outputs()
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

    def preprocess(self, ranges: npt.ArrayLike, geometry: ScanGeometry) -> Preprocessed:
        """The shared preprocessing with this model's beams and invalid value."""
        return preprocess_scan(
            ranges, geometry, beams=self.meta.beams, invalid_value=self.meta.invalid_value
        )

    def predict_proba(self, x: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Class probabilities for preprocessed ranges, shape ``(n, beams)`` → ``(n, classes)``."""
        x2 = np.ascontiguousarray(x, dtype=np.float32).reshape(-1, self.meta.beams)
        out: npt.NDArray[np.float32] = self.session.run(self._outputs, {self._input: x2})[0]
        return out

    def predict_scan(
        self, ranges: npt.ArrayLike, geometry: ScanGeometry
    ) -> tuple[int, npt.NDArray[np.float32], Preprocessed]:
        """Preprocess one raw scan and run the model: (class index, probabilities, preprocessed)."""
        pre = self.preprocess(ranges, geometry)
        probs = self.predict_proba(pre.ranges)[0]
        return int(probs.argmax()), probs, pre
