"""The robot's tests: run inside the robot venvs that ``scripts/robot_env.py`` makes."""

from __future__ import annotations

import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "robot: runs in (or makes) a robot venv: numpy, onnxruntime, ROS from pip"
    )
