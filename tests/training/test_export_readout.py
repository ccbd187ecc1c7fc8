"""training.export: an MLP is exported with its last hidden layer as a second output and
``training.readout`` naming its output layer, so that aisra.adaptive_policy can adapt it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
onnx = pytest.importorskip("onnx")

from aisra.adaptive_policy import AdaptivePolicy  # noqa: E402
from aisra.errors import ModelError  # noqa: E402
from aisra.labels import CLASS_NAMES  # noqa: E402
from aisra.onnx_tensors import read_initializers  # noqa: E402
from aisra.policy import OnnxPolicy  # noqa: E402
from harness.sector_model import scaler_dict  # noqa: E402
from harness.synthetic import labeled_scans  # noqa: E402
from training.export import export_artifact, output_layer, torch_probabilities  # noqa: E402
from training.nets import MLP  # noqa: E402


def export(mlp: MLP, out: Path, rows: np.ndarray | None = None) -> dict:
    meta = export_artifact(
        mlp, out, classes=list(CLASS_NAMES), beams=360, scaler=scaler_dict(), train_rows=rows
    )
    return meta.training["readout"]


@pytest.mark.parametrize("zero_bias", [False, True])
def test_the_features_output_and_the_named_output_layer(tmp_path: Path, zero_bias: bool) -> None:
    torch.manual_seed(1)
    mlp = MLP(360, (20, 12), len(CLASS_NAMES))  # biases start at zero
    if not zero_bias:
        with torch.no_grad():
            for p in mlp.parameters():
                p.add_(0.05 * torch.randn_like(p))
    x, _ = labeled_scans(30, 360, CLASS_NAMES, seed=2)
    readout = export(mlp, tmp_path, x)
    assert readout["layout"] == "out_in" and readout["features"] == "features"
    graph = OnnxPolicy(tmp_path)
    probs, feats = graph.session.run(["probabilities", "features"], {"ranges": x})
    # Parity with PyTorch (the aisra-train check) and the features are the last hidden layer.
    np.testing.assert_allclose(probs, torch_probabilities(mlp, scaler_dict(), x), atol=1e-6)
    scale = 1.0 / 3.5
    with torch.no_grad():
        hidden = mlp.layers[:-1](torch.as_tensor(x * np.float32(scale))).numpy()
    np.testing.assert_allclose(feats, hidden, atol=1e-5)
    assert (feats >= 0).all()  # after the ReLU
    # The named initializers are the output layer (an all-zero bias is put back, not folded).
    inits = read_initializers((tmp_path / "model.onnx").read_bytes())
    last = mlp.layers[-1]
    assert isinstance(last, torch.nn.Linear)
    np.testing.assert_array_equal(inits[readout["weights"]], last.weight.detach().numpy())
    np.testing.assert_array_equal(inits[readout["bias"]], last.bias.detach().numpy())
    # The target logit is the model's typical margin on the rows given (at least 1).
    assert readout["target"] >= 1.0
    ad = AdaptivePolicy(tmp_path)
    assert ad.rls.W.shape == (13, len(CLASS_NAMES))


def test_without_train_rows_the_target_is_one(tmp_path: Path) -> None:
    readout = export(MLP(360, (8,), len(CLASS_NAMES)), tmp_path)
    assert readout["target"] == 1.0


def test_a_gemm_bias_from_a_node_is_refused_not_zeroed() -> None:
    from onnx import TensorProto, helper, numpy_helper

    w = numpy_helper.from_array(np.ones((3, 4), np.float32), "fc.weight")
    bias = numpy_helper.from_array(np.full(3, 0.5, np.float32), "value")
    nodes = [
        helper.make_node("Constant", [], ["bias_c"], value=bias),
        helper.make_node("Gemm", ["features", "fc.weight", "bias_c"], ["logits"], transB=1),
        helper.make_node("Softmax", ["logits"], ["probabilities"], axis=1),
    ]
    graph = helper.make_graph(
        nodes,
        "constant_bias",
        [helper.make_tensor_value_info("features", TensorProto.FLOAT, [1, 4])],
        [helper.make_tensor_value_info("probabilities", TensorProto.FLOAT, [1, 3])],
        [w],
    )
    data = helper.make_model(graph).SerializeToString()
    with pytest.raises(ModelError, match="constant_bias.*bias_c.*not an initializer"):
        output_layer(data)
    # Without the third input the zero bias is still added.
    del graph.node[1].input[2:]
    del graph.node[0]
    fixed, readout = output_layer(helper.make_model(graph).SerializeToString())
    assert readout["bias"] == "fc.bias" and readout["layout"] == "out_in"
    np.testing.assert_array_equal(read_initializers(fixed)["fc.bias"], np.zeros(3, np.float32))
