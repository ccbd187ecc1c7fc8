"""Start-up: each bad model or parameter ends the node with one fatal line and status 2; a good
start imports neither torch, pandas nor scikit-learn."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from aisra.artifact import MODEL_JSON, MODEL_ONNX, sha256_file  # noqa: E402
from harness.process import NodeProcess, ros_environment  # noqa: E402


def edit_json(d: Path, **changes: object) -> None:
    meta = json.loads((d / MODEL_JSON).read_text())
    meta.update(changes)
    (d / MODEL_JSON).write_text(json.dumps(meta))


def corrupt_onnx(d: Path) -> None:
    (d / MODEL_ONNX).write_bytes(b"this is not an ONNX model")
    edit_json(d, onnx_sha256=sha256_file(d / MODEL_ONNX))


# name: (break the copied model dir, extra parameters, what the fatal line says, names a file)
CASES: dict[str, tuple[Callable[[Path], object], dict[str, object], str, str | None]] = {
    "no-model-dir": (lambda d: None, {"model_dir": ""}, "model_dir is empty", None),
    "missing-json": (lambda d: (d / MODEL_JSON).unlink(), {}, "no model.json here", MODEL_JSON),
    "missing-onnx": (lambda d: (d / MODEL_ONNX).unlink(), {}, "no model.onnx here", MODEL_ONNX),
    "sha-mismatch": (
        lambda d: (d / MODEL_ONNX).write_bytes((d / MODEL_ONNX).read_bytes() + b"\0"),
        {},
        "does not match model.json",
        MODEL_ONNX,
    ),
    "wrong-width": (
        lambda d: edit_json(d, beams=180),
        {},
        "input width 360 does not match model.json's beams 180",
        MODEL_ONNX,
    ),
    "schema-version": (
        lambda d: edit_json(d, schema_version=99),
        {},
        "schema_version is 99",
        MODEL_JSON,
    ),
    "corrupt-onnx": (corrupt_onnx, {}, "onnxruntime cannot load it", MODEL_ONNX),
    "bad-parameter": (lambda d: None, {"low_confidence": "drift"}, "low_confidence", None),
    "wrong-type": (lambda d: None, {"stop_distance": "near"}, "stop_distance", None),
    "out-of-range": (lambda d: None, {"min_confidence": 2.0}, "min_confidence out of range", None),
    "in-range-but-bad": (lambda d: None, {"scan_timeout": 0.0}, "scan_timeout must be", None),
    "removed-parameter": (
        lambda d: None,
        {"forward_model_dir": "/nonexistent"},
        "parameter forward_model_dir no longer exists: the node rides through with forward_model: "
        "rigid",
        None,
    ),
    "unknown-provider": (
        lambda d: None,
        {"providers": ["NoSuchExecutionProvider"]},
        "no provider NoSuchExecutionProvider",
        MODEL_ONNX,
    ),
}


@pytest.mark.parametrize("case", CASES)
def test_bad_start_up_is_one_fatal_line(case: str, synthetic_model: Path, tmp_path: Path) -> None:
    breaks, params, says, names_file = CASES[case]
    model = tmp_path / "model"
    shutil.copytree(synthetic_model, model)
    breaks(model)
    node = NodeProcess(params={"model_dir": model, **params}, log_dir=tmp_path / "log")
    node.start()
    try:
        code = node.wait_exit(30)
    finally:
        node.stop()
    fatal = [line for line in node.lines if "FATAL" in line]
    assert code == 2, node.output
    assert len(fatal) == 1, node.output
    assert says in fatal[0]
    if names_file:
        assert str(model / names_file) in fatal[0]
    assert "Traceback" not in node.output


def test_starting_the_node_imports_no_desktop_libraries(
    synthetic_model: Path, tmp_path: Path
) -> None:
    code = (
        "import sys, rclpy\n"
        "from ros_nodes.aisra_node import create_node\n"
        f"rclpy.init(args=['aisra-node', '--ros-args', '-p', 'model_dir:={synthetic_model}'])\n"
        "node = create_node()\n"
        "print('HEAVY', sorted(m for m in ('torch', 'pandas', 'sklearn') if m in sys.modules))\n"
        "print('CORE', 'onnxruntime' in sys.modules, 'aisra.control' in sys.modules)\n"
        "node.destroy_node(); rclpy.shutdown()\n"
    )
    env = ros_environment() | {"ROS_LOG_DIR": str(tmp_path)}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    assert "HEAVY []" in out.stdout
    assert "CORE True True" in out.stdout


def test_shutdown_publishes_a_zero_velocity(synthetic_model: Path, tmp_path: Path) -> None:
    from harness.client import ScanClient
    from harness.synthetic import canonical_geometry, class_ranges

    g = canonical_geometry()
    # A long watchdog timeout: the zero must be the shutdown's, not the watchdog's.
    params = {"model_dir": synthetic_model, "scan_timeout": 60.0}
    node = NodeProcess(params=params, log_dir=tmp_path)
    with node, ScanClient() as client:
        client.wait_connected()
        moving = client.request(class_ranges("forward", g), g, timeout=10)
        assert moving.command.linear > 0
        assert node.stop() == 0
        last = client.wait_for(
            lambda: next(
                (c for c in client.commands if c.received_ns > moving.command.received_ns), None
            ),
            10,
            "the zero velocity at shutdown",
        )
    assert (last.linear, last.angular) == (0.0, 0.0)


def test_help_prints_usage_and_every_parameter(tmp_path: Path) -> None:
    """``aisra-node --help`` starts no node: usage and the schema's parameters, exit 0."""
    from aisra.settings import schema

    env = ros_environment() | {"ROS_LOG_DIR": str(tmp_path)}
    out = subprocess.run(
        [sys.executable, "-m", "ros_nodes.aisra_node", "--help"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("usage: aisra-node --ros-args -p model_dir:=DIR")
    assert "FATAL" not in out.stdout + out.stderr
    listed = {line.split(" = ")[0].strip() for line in out.stdout.splitlines() if " = " in line}
    assert {f.name for f in schema()} <= listed
