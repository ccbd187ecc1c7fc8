"""What a colcon workspace on the robot needs: package.xml, the ament marker, setup.py, launch."""

from __future__ import annotations

import ast
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import ros_nodes

PKG = Path(ros_nodes.__file__).resolve().parent
PACKAGE = "aisra_ros"


def test_package_xml_names_an_ament_python_package() -> None:
    root = ET.parse(PKG / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == PACKAGE
    assert root.findtext("export/build_type") == "ament_python"
    deps = {e.text for e in root.findall("exec_depend")}
    assert {"rclpy", "sensor_msgs", "geometry_msgs", "std_srvs", "diagnostic_msgs"} <= deps
    assert (PKG / "resource" / PACKAGE).is_file()


def test_launch_file_runs_this_package_executable() -> None:
    tree = ast.parse((PKG / "launch" / "aisra.launch.py").read_text())
    nodes = [
        {kw.arg: kw.value.value for kw in node.keywords if isinstance(kw.value, ast.Constant)}
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "Node"
    ]
    ours = [n for n in nodes if n.get("package") == PACKAGE]
    # one Node for both executables (the plain one, or the lifecycle one: launch argument)
    assert ours == [{"package": PACKAGE, "name": "aisra_inference", "output": "screen"}]
    executables = {
        e.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Tuple)
        for e in node.elts
        if isinstance(e, ast.Constant) and str(e.value).startswith("aisra_")
    }
    assert executables == {"aisra_node", "aisra_lifecycle_node"}
    # and RViz (rviz:=true)
    assert [n for n in nodes if n.get("package") != PACKAGE] == [
        {"package": "rviz2", "executable": "rviz2", "name": "rviz2"}
    ]
    names = {f.name for f in tree.body if isinstance(f, ast.FunctionDef)}
    assert "generate_launch_description" in names


def test_setup_py_builds_the_node_and_core(tmp_path: Path) -> None:
    """What colcon's ament_python build runs: setup.py build in the package folder."""
    out = subprocess.run(
        [sys.executable, "setup.py", "-q", "build", "--build-base", str(tmp_path)],
        cwd=PKG,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    lib = tmp_path / "lib"
    for module in ("ros_nodes/aisra_node.py", "ros_nodes/interface.py", "aisra/control.py"):
        assert (lib / module).is_file(), module
    for absent in ("harness", "sim", "training", "data_tools", "ros_nodes/harness.py"):
        assert not (lib / absent).exists(), f"{absent} must not ship to the robot"
    for data in (
        "resource/aisra_ros",
        "package.xml",
        "launch/aisra.launch.py",
        "config/aisra.yaml",
    ):
        assert (PKG / data).is_file(), data
    # setup.cfg puts the executable where `ros2 run aisra_ros aisra_node` looks.
    assert "install_scripts=$base/lib/aisra_ros" in (PKG / "setup.cfg").read_text()


def test_launch_description_declares_the_documented_arguments() -> None:
    """Where ROS's launch is installed (apt; launch_ros is not on the package index)."""
    pytest.importorskip("launch_ros", reason="launch_ros comes with ROS from apt, not from pip")
    import importlib.util

    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument
    from launch.utilities import perform_substitutions

    spec = importlib.util.spec_from_file_location("aisra_launch", PKG / "launch/aisra.launch.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    args = {
        e.name: perform_substitutions(LaunchContext(), e.default_value)
        for e in description.entities
        if isinstance(e, DeclareLaunchArgument)
    }
    assert set(args) == {
        "model_dir",
        "params_file",
        "use_stamped",
        "scan_topic",
        "cmd_vel_topic",
        "namespace",
        "use_sim_time",
        "rviz",
        "lifecycle",
    }
    # share/aisra_ros/launch/ → share/aisra_ros/config/aisra.yaml, as installed (and here).
    assert Path(args["params_file"]) == PKG / "config" / "aisra.yaml"
    assert args["use_stamped"] == "false" and args["scan_topic"] == "scan"
