"""What machine and software the figures come from (portable: x86-64, aarch64/Jetson, others)."""

from __future__ import annotations

import importlib.metadata
import os
import platform
import re
from pathlib import Path
from typing import Any

import numpy as np


def _read(path: str) -> str:
    try:
        return Path(path).read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ""


def cpu_model() -> str:
    """The CPU's name from /proc/cpuinfo (x86 "model name"; Arm "Hardware"/"CPU part"), else
    the device-tree model (Jetson), else ``platform.processor()``."""
    info = _read("/proc/cpuinfo")
    for key in ("model name", "Hardware", "Processor", "cpu model"):
        m = re.search(rf"^{key}\s*:\s*(.+)$", info, re.MULTILINE)
        if m and m.group(1).strip():
            return m.group(1).strip()
    board = _read("/proc/device-tree/model").strip("\x00 \n")
    if board:
        return board
    parts = sorted(set(re.findall(r"^CPU part\s*:\s*(\S+)$", info, re.MULTILINE)))
    if parts:
        return f"Arm CPU part {'/'.join(parts)}"
    return platform.processor() or "unknown"


def os_name() -> str:
    m = re.search(r'^PRETTY_NAME="?([^"\n]+)"?$', _read("/etc/os-release"), re.MULTILINE)
    return m.group(1) if m else platform.platform()


def ros_distro() -> str | None:
    """``$ROS_DISTRO`` (a sourced ROS), else the ``ros-<distro>-rclpy`` wheel's distro, else
    ``None`` when rclpy is not there at all."""
    if os.environ.get("ROS_DISTRO"):
        return os.environ["ROS_DISTRO"]
    for dist in importlib.metadata.distributions():
        m = re.fullmatch(r"ros-([a-z]+)-rclpy", (dist.metadata["Name"] or "").lower())
        if m:
            return m.group(1)
    try:
        importlib.metadata.version("rclpy")
    except importlib.metadata.PackageNotFoundError:
        return None
    return "unknown"


def _version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def platform_info() -> dict[str, Any]:
    import onnxruntime as ort

    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        usable = os.cpu_count() or 0
    board = _read("/proc/device-tree/model").strip("\x00 \n")
    return {
        "cpu": cpu_model(),
        "board": board or None,
        "cores": os.cpu_count(),
        "cores_usable": usable,
        "arch": platform.machine(),
        "os": os_name(),
        "kernel": platform.release(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "onnxruntime": ort.__version__,
        "onnxruntime_providers": ort.get_available_providers(),
        "torch": _version("torch"),
        "rclpy": _version("rclpy"),
        "ros_distro": ros_distro(),
        "rmw_implementation": os.environ.get("RMW_IMPLEMENTATION"),
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }
