"""``make test``'s way into the robot venvs: make each one, run the robot's tests inside it.

Each case is a ROS distribution from the package index on a Python version a robot runs:
Jazzy on Python 3.10 (Ubuntu 22.04's, as on JetPack 6 with Humble; Humble itself is not on the
package index) and Kilted on Python 3.12 (Ubuntu 24.04's), and Kilted again with the node on
rclpy's events executor (``-events``: ``AISRA_NODE_EXECUTOR=events``, which the harness passes
to every node it starts as ``-p executor:=events``). ``floor-3.10`` is the core alone on the
oldest numpy and onnxruntime that pyproject allows (its tests only: no ROS there). Each venv
installs from its lock (``lock/robot-*.txt``). ``AISRA_ROBOT_ENVS`` picks others
(``"jazzy-3.12 kilted-3.12 jazzy-3.10-events"``). ``scripts/robot_env.py`` makes the venv
(numpy, onnxruntime, ROS rclpy and messages, pytest; colcon beside it) and runs its
``ROBOT_TESTS`` there: the colcon build and DDS run of ``test_robot_install.py`` and the node's
own tests that need only the robot's libraries. A case skips, saying why, when its Python or
its packages cannot be had (no package index); ``AISRA_REQUIRE_ROBOT=1`` makes that a failure.
"""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import pytest

from harness.process import EXECUTOR_ENV

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "robot_env.py"
DEFAULT_ENVS = "jazzy-3.10 kilted-3.12 kilted-3.12-events floor-3.10"
ENVS = os.environ.get("AISRA_ROBOT_ENVS", DEFAULT_ENVS).split()

pytestmark = [
    pytest.mark.robot,
    pytest.mark.slow,
    pytest.mark.skipif(
        bool(os.environ.get("AISRA_ROBOT_COLCON")), reason="already inside a robot venv"
    ),
]


@pytest.mark.parametrize("env", ENVS)
def test_robot_tests_pass_in_the_robot_venv(
    env: str, tmp_path: Path, robot_venv: Callable[[str, str], Path]
) -> None:
    distro, python, *executor = env.split("-")
    robot_venv(distro, python)
    report = tmp_path / "report.xml"
    cmd = [sys.executable, str(SCRIPT), "test", "--distro", distro, "--python", python]
    child = {k: v for k, v in os.environ.items() if k != EXECUTOR_ENV}
    if executor:
        child[EXECUTOR_ENV] = executor[0]
    out = subprocess.run(
        [*cmd, "-q", f"--junitxml={report}"],
        capture_output=True,
        text=True,
        timeout=900,
        env=child,
    )
    tail = (out.stdout + out.stderr)[-6000:]
    assert out.returncode == 0, tail
    cases = list(ET.parse(report).getroot().iter("testcase"))
    if distro == "floor":  # the core's tests on the oldest numpy and onnxruntime allowed
        ran = [c for c in cases if c.find("skipped") is None]
        assert len(ran) >= 50, tail
        return
    install = [c for c in cases if c.get("classname", "").endswith("test_robot_install")]
    assert len(install) >= 10, tail
    skipped = [c.get("name") for c in install if c.find("skipped") is not None]
    assert skipped == [], f"skipped in the robot venv: {skipped}\n{tail}"
