"""Every kind of model we export loads, and answers the same, on the oldest onnxruntime that
pyproject allows: the robot venv ``floor`` (``scripts/robot_env.py``, ``lock/robot-floor-*``)
holds numpy and onnxruntime at their lower bounds and nothing else; the model is exported here,
by this environment's torch, and run there through the robot core's own policy."""

from __future__ import annotations

import json
import os
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import onnx
import pytest

from aisra.policy import OnnxPolicy
from training.cli import main
from training.export import ONNX_IR_VERSION, ONNX_OPSET

REPO = Path(__file__).resolve().parents[2]
FLOOR_PYTHON = "3.10"  # scripts/robot_env.py FLOOR_PYTHON
# Run in the floor venv: the policy's probabilities for the rows in argv[1], per model dir.
FLOOR_RUN = """
import json, sys
import numpy as np, onnxruntime
from aisra.policy import OnnxPolicy
x = np.load(sys.argv[1])
probs = {d: OnnxPolicy(d).predict_proba(x).tolist() for d in sys.argv[3:]}
versions = {"numpy": np.__version__, "onnxruntime": onnxruntime.__version__}
open(sys.argv[2], "w").write(json.dumps({"versions": versions, "probs": probs}))
"""
KINDS = {
    "mlp": [],
    "esn": ["--model", "esn", "--units", "40", "--pool", "8", "--washout", "0"],
    "history": ["--model", "history"],
}

pytestmark = pytest.mark.slow


def test_exported_models_run_on_the_oldest_onnxruntime(
    dataset_dir: Path, tmp_path: Path, tiny_args: list[str], robot_venv: Callable[[str, str], Path]
) -> None:
    floor = robot_venv("floor", FLOOR_PYTHON)
    models = []
    for kind, args in KINDS.items():
        out = tmp_path / kind
        assert main([str(dataset_dir), "-o", str(out), *args, *tiny_args]) == 0
        graph = onnx.load(str(out / "model.onnx"))
        assert graph.ir_version == ONNX_IR_VERSION
        assert max(o.version for o in graph.opset_import if o.domain in ("", "ai.onnx")) <= (
            ONNX_OPSET
        )
        models.append(out)
    beams = OnnxPolicy(models[0]).meta.beams
    x = np.random.default_rng(3).random((60, beams), dtype=np.float32)
    np.save(tmp_path / "x.npy", x)
    result = tmp_path / "floor.json"
    env = {"PATH": os.environ["PATH"], "HOME": os.environ.get("HOME", "/"), "PYTHONPATH": str(REPO)}
    run = subprocess.run(
        [str(floor), "-c", FLOOR_RUN, str(tmp_path / "x.npy"), str(result), *map(str, models)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    there = json.loads(result.read_text())
    assert there["versions"]["onnxruntime"].startswith("1.17."), there["versions"]
    for d in models:
        here = OnnxPolicy(d).predict_proba(x)
        old = np.asarray(there["probs"][str(d)], dtype=np.float32)
        assert old.shape == here.shape
        assert (old.argmax(1) == here.argmax(1)).all(), d.name
        assert np.abs(old - here).max() <= 1e-5, d.name
