"""The launch file's ``rviz`` and ``lifecycle`` arguments, and the RViz config they open.

ROS's ``launch`` and ``launch_ros`` are not on the package index, so the launch file is loaded
with recording stand-ins for them (``harness.launch_file``, as tests/robot/test_robot_install.py
does with the installed one), and what it asks for is checked: the plain node unless
``lifecycle``, the lifecycle node if it, with the same parameters and remaps; RViz with this
package's config if ``rviz``. The config itself names the node's topics and frame.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

import ros_nodes
from aisra.settings import Settings
from harness.launch_file import load_launch_file
from ros_nodes.interface import NODE_NAME
from ros_nodes.setup import DATA_FILES

PKG = Path(ros_nodes.__file__).resolve().parent
RVIZ = PKG / "rviz" / "aisra.rviz"


@pytest.fixture(scope="module")
def entities() -> list[Any]:
    return load_launch_file(PKG / "launch" / "aisra.launch.py", "aisra_launch_options")[1]


def _kind(e: Any) -> str:
    return type(e).__name__


def _condition(e: Any) -> tuple[str, str]:
    """``(IfCondition|UnlessCondition, the launch argument it reads)``."""
    c = e.kwargs["condition"]
    (conf,) = c.args
    assert _kind(conf) == "LaunchConfiguration"
    return _kind(c), conf.args[0]


def test_both_arguments_default_to_off(entities: list[Any]) -> None:
    declared = {
        e.args[0]: e.kwargs["default_value"]
        for e in entities
        if _kind(e) == "DeclareLaunchArgument"
    }
    assert declared["rviz"] == "false" and declared["lifecycle"] == "false"


def test_lifecycle_picks_the_managed_executable_with_the_same_node(entities: list[Any]) -> None:
    ours = {
        e.kwargs["executable"]: e
        for e in entities
        if _kind(e) == "Node" and e.kwargs["package"] == "aisra_ros"
    }
    assert set(ours) == {"aisra_node", "aisra_lifecycle_node"}
    assert _condition(ours["aisra_node"]) == ("UnlessCondition", "lifecycle")
    assert _condition(ours["aisra_lifecycle_node"]) == ("IfCondition", "lifecycle")
    plain, managed = (
        {k: v for k, v in ours[x].kwargs.items() if k not in ("executable", "condition")}
        for x in ("aisra_node", "aisra_lifecycle_node")
    )
    assert plain.keys() == managed.keys()
    assert plain["name"] == managed["name"] == NODE_NAME
    assert [(src, dst.args) for src, dst in plain["remappings"]] == [
        (src, dst.args) for src, dst in managed["remappings"]
    ]
    assert plain["parameters"][1].keys() == managed["parameters"][1].keys()
    # the console script of the same name runs the lifecycle node's main
    setup = (PKG / "setup.py").read_text()
    assert '"aisra_lifecycle_node = ros_nodes.lifecycle_node:main"' in setup


def test_rviz_opens_the_installed_config(entities: list[Any]) -> None:
    (rviz,) = [e for e in entities if _kind(e) == "Node" and e.kwargs["package"] == "rviz2"]
    assert _condition(rviz) == ("IfCondition", "rviz")
    flag, path = rviz.kwargs["arguments"]
    assert flag == "-d" and Path(path) == RVIZ and RVIZ.is_file()
    # installed beside the launch file by colcon (setup.py) and by pip (package data)
    assert ("share/aisra_ros/rviz", ["rviz/aisra.rviz"]) in DATA_FILES
    package_data = (
        (PKG.parent / "pyproject.toml").read_text().split("[tool.setuptools.package-data]")[1]
    )
    assert '"rviz/*.rviz"' in package_data.split("ros_nodes = [", 1)[1].split("]", 1)[0]


def test_the_rviz_config_shows_the_scan_markers_and_cmd_vel_in_the_base_frame() -> None:
    config = yaml.safe_load(RVIZ.read_text())
    manager = config["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == Settings().base_frame
    topics = {d["Class"]: d["Topic"]["Value"] for d in manager["Displays"] if "Topic" in d}
    assert topics == {
        "rviz_default_plugins/LaserScan": "/scan",
        "rviz_default_plugins/MarkerArray": f"/{NODE_NAME}/markers",
        "rviz_default_plugins/TwistStamped": "/cmd_vel",
    }
    scan = next(d for d in manager["Displays"] if d["Class"].endswith("LaserScan"))
    assert scan["Topic"]["Reliability Policy"] == "Best Effort"  # the node's sensor-data QoS
