"""The robot's install: built by colcon, started from its install tree, driven over DDS.

This file runs inside a robot environment made by ``scripts/robot_env.py``: a venv holding only
numpy, onnxruntime and one ROS distribution's rclpy and message packages (``ros-jazzy-*`` or
``ros-kilted-*`` from the package index), plus pytest; colcon lies beside it, not in it. Run it
with ``make robot-test`` (``make test`` does, through ``tests/robot/test_robot_envs.py``);
anywhere else it skips. Step by step:

1. nothing from the desktop side can even be imported here (torch, pandas, scikit-learn, scipy,
   matplotlib);
2. a colcon workspace with this repository as ``src/aisra`` (as a clone would be) builds
   ``aisra_ros`` with ``colcon build --packages-select aisra_ros``;
3. its install tree holds the ``aisra_node`` executable, the launch file, the parameter file,
   ``package.xml``, the ament index entry, and the ``ros_nodes`` and ``aisra`` (core) packages
   as they are in the repository, and nothing else: no simulator, demo, training, extraction,
   benchmarks or test plumbing; the installed launch file, loaded with stand-ins for ``launch``
   and ``launch_ros`` (not on the package index), declares the documented arguments and points
   at the installed parameter file and executable;
4. the installed node, started as ``ros2 run aisra_ros aisra_node`` would (``source
   install/setup.bash``, then the executable, with the installed parameter file) on the
   committed torch-free model ``tests/fixtures/sector_model``, logs its ready line and, over DDS,
   answers each class's scene with that class's velocity, stops in the stop zone, takes a live
   parameter, disengages on ``~/enable``, sends zeros from its watchdog, and a zero at shutdown
   (SIGINT or SIGTERM). ``AISRA_NODE_EXECUTOR=events`` runs all of it on rclpy's events executor.

The test client (``harness.client``, from the source tree) runs in this process; the node runs
from the install tree only.
"""

from __future__ import annotations

import ast
import filecmp
import importlib.metadata
import importlib.util
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from aisra.artifact import MODEL_ONNX, sha256_file
from aisra.labels import CLASS_NAMES
from aisra.policy import OnnxPolicy
from harness.launch_file import load_launch_file
from ros_nodes.interface import NODE_NAME

REPO = Path(__file__).resolve().parents[2]
SECTOR_MODEL = REPO / "tests" / "fixtures" / "sector_model"
PACKAGE = "aisra_ros"
# Set by scripts/robot_env.py for the robot venv it runs this file in.
COLCON = os.environ.get("AISRA_ROBOT_COLCON")
DISTRO = os.environ.get("AISRA_ROBOT_DISTRO", "")

pytestmark = pytest.mark.robot
if not COLCON:
    pytest.skip(
        "runs in a robot venv: make robot-test (make test runs it via test_robot_envs.py)",
        allow_module_level=True,
    )

# What may not be installed here: the desktop side's libraries (import name: distribution).
DESKTOP = {
    "torch": "torch",
    "pandas": "pandas",
    "sklearn": "scikit-learn",
    "scipy": "scipy",
    "matplotlib": "matplotlib",
}
# What an installed module may import besides the standard library and its own two packages.
ROBOT_LIBRARIES = {
    "numpy",
    "onnxruntime",
    "setuptools",
    "launch",
    "launch_ros",
    "rclpy",
    "rcl_interfaces",
    "builtin_interfaces",
    "sensor_msgs",
    "geometry_msgs",
    "std_srvs",
    "std_msgs",
    "diagnostic_msgs",
    "visualization_msgs",
    "lifecycle_msgs",
    "tf2_ros",  # optional (ros_nodes.frames imports it if present): apt's ROS has it, pip's not
}
NOT_FOR_THE_ROBOT = ("sim", "training", "data_tools", "harness", "benchmarks", "tests", "demo")
PY = f"{sys.version_info[0]}.{sys.version_info[1]}"
SITE = f"lib/python{PY}/site-packages"
SCAN_TIMEOUT = 0.5  # the parameter file's
TIMEOUT = 10.0


# -- 1. the environment ---------------------------------------------------------------------


def test_the_environment_has_nothing_from_the_desktop_side() -> None:
    for module, dist in DESKTOP.items():
        assert importlib.util.find_spec(module) is None, f"{module} is importable here"
        with pytest.raises(importlib.metadata.PackageNotFoundError):
            importlib.metadata.distribution(dist)
    rclpy = importlib.metadata.distribution(f"ros-{DISTRO}-rclpy")
    assert rclpy.version, "the distribution's rclpy is what this venv runs"
    for needed in ("numpy", "onnxruntime", "rclpy", "sensor_msgs", "diagnostic_msgs"):
        assert importlib.util.find_spec(needed) is not None, needed


# -- 2. the colcon build ----------------------------------------------------------------------


def _clone_like_copy(dst: Path) -> None:
    """The repository as a fresh clone has it: no virtualenvs, caches or build output."""

    def ignore(folder: str, names: list[str]) -> list[str]:
        junk = {"__pycache__", "build", "install", "log", "demo_out", "bench_out"}
        return [n for n in names if n.startswith(".") or n in junk or n.endswith(".egg-info")]

    shutil.copytree(REPO, dst, ignore=ignore)


@pytest.fixture(scope="module")
def install(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``colcon build --packages-select aisra_ros`` in a new workspace; its ``install/``."""
    assert COLCON
    ws = tmp_path_factory.mktemp("ros2_ws")
    _clone_like_copy(ws / "src" / "aisra")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("AMENT_", "COLCON_"))}
    env["PYTHONPATH"] = COLCON  # colcon itself; the venv's python runs it and setup.py
    t0 = time.monotonic()
    out = subprocess.run(
        [sys.executable, "-m", "colcon", "build", "--packages-select", PACKAGE],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    seconds = time.monotonic() - t0
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"Finished <<< {PACKAGE}" in out.stdout, out.stdout
    print(f"colcon build: {seconds:.1f} s")
    return ws / "install"


# -- 3. the install tree ----------------------------------------------------------------------


def _installed_files(prefix: Path) -> set[str]:
    return {
        p.relative_to(prefix).as_posix()
        for p in prefix.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    }


def _robot_modules() -> dict[str, Path]:
    """What should be installed as Python: every module of ``ros_nodes`` and ``aisra``."""
    found = {
        f"{SITE}/{pkg}/{p.name}": p
        for pkg in ("ros_nodes", "aisra")
        for p in sorted((REPO / pkg).glob("*.py"))
    }
    del found[f"{SITE}/ros_nodes/setup.py"]  # the build script, not a module
    return found


def test_install_tree_holds_the_node_and_nothing_else(install: Path) -> None:
    prefix = install / PACKAGE
    files = _installed_files(prefix)

    exe = prefix / "lib" / PACKAGE / "aisra_node"  # where `ros2 run aisra_ros aisra_node` looks
    assert os.access(exe, os.X_OK)
    assert exe.read_text().splitlines()[0] == f"#!{sys.executable}"
    egg_info = prefix / SITE / f"{PACKAGE}-0.1.0-py{PY}.egg-info"
    assert "aisra_node = ros_nodes.aisra_node:main" in (egg_info / "entry_points.txt").read_text()
    share = {
        f"share/{PACKAGE}/package.xml": REPO / "ros_nodes" / "package.xml",
        f"share/{PACKAGE}/launch/aisra.launch.py": REPO / "ros_nodes/launch/aisra.launch.py",
        f"share/{PACKAGE}/config/aisra.yaml": REPO / "ros_nodes/config/aisra.yaml",
        f"share/{PACKAGE}/rviz/aisra.rviz": REPO / "ros_nodes/rviz/aisra.rviz",
        **{
            f"share/{PACKAGE}/config/presets/{p.name}": p
            for p in sorted((REPO / "ros_nodes/config/presets").glob("*.yaml"))
        },
        f"share/ament_index/resource_index/packages/{PACKAGE}": REPO
        / "ros_nodes/resource"
        / PACKAGE,
    }
    modules = _robot_modules()
    for rel, src in {**share, **modules}.items():
        assert rel in files, f"{rel} is not installed"
        assert filecmp.cmp(prefix / rel, src, shallow=False), f"{rel} differs from {src}"

    python = {f for f in files if f.startswith(f"{SITE}/") and "egg-info" not in f}
    assert python == set(modules), "only ros_nodes and aisra are installed as Python"
    tops = {Path(f).relative_to(SITE).parts[0] for f in files if f.startswith(f"{SITE}/")}
    assert {t for t in tops if not t.endswith(".egg-info")} == {"ros_nodes", "aisra"}
    for f in files:
        stem = {Path(part).stem for part in Path(f).parts}
        assert not stem & set(NOT_FOR_THE_ROBOT), f"{f} must not ship to the robot"
    # The rest is colcon's and ament's bookkeeping: environment hooks and package markers.
    executables = {f"lib/{PACKAGE}/aisra_node", f"lib/{PACKAGE}/aisra_lifecycle_node"}
    others = files - set(modules) - set(share) - executables
    for f in others:
        assert (
            f.startswith((f"share/{PACKAGE}/hook/", f"share/{PACKAGE}/package."))
            or f == f"share/colcon-core/packages/{PACKAGE}"
            or ".egg-info/" in f
        ), f"unexpected file {f}"


def test_installed_modules_import_only_robot_libraries(install: Path) -> None:
    site = install / PACKAGE / SITE
    allowed = ROBOT_LIBRARIES | {"aisra", "ros_nodes", "__future__"} | set(sys.stdlib_module_names)
    for path in sorted(site.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                tops = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                tops = [node.module.split(".")[0]]
            else:
                continue
            for top in tops:
                assert top in allowed, f"{path.relative_to(site)}:{node.lineno} imports {top}"


def _sourced(install: Path, *command: str) -> list[str]:
    """``command`` run after ``source install/setup.bash``, as a robot's shell would."""
    return ["bash", "-c", 'source "$0/setup.bash" && exec "$@"', str(install), *command]


def _robot_env() -> dict[str, str]:
    """This environment without anything pointing at the source tree or at colcon."""
    drop = ("PYTHONPATH", "AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "AISRA_ROBOT_COLCON")
    return {k: v for k, v in os.environ.items() if k not in drop}


def test_the_installed_node_imports_from_the_install_tree(install: Path, tmp_path: Path) -> None:
    code = (
        "import sys, ros_nodes.aisra_node, aisra.policy, onnxruntime\n"
        "print(ros_nodes.aisra_node.__file__)\n"
        "print(aisra.policy.__file__)\n"
        f"print(sorted(set(sys.modules) & {set(DESKTOP)!r}))\n"
    )
    out = subprocess.run(
        _sourced(install, sys.executable, "-c", code),
        cwd=tmp_path,
        env=_robot_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    node_file, policy_file, heavy = out.stdout.splitlines()
    site = install / PACKAGE / SITE
    assert Path(node_file) == site / "ros_nodes" / "aisra_node.py"
    assert Path(policy_file) == site / "aisra" / "policy.py"
    assert heavy == "[]"


# -- 3b. the installed launch file ------------------------------------------------------------
# ROS's `launch` and `launch_ros` are not on the package index, so `ros2 launch` cannot run in a
# robot venv. The installed launch file is loaded with recording stand-ins for those two modules
# only (harness.launch_file; nothing else is replaced), and what it asks `launch` to do is
# checked against the install tree and the docs. Not tested here: that `launch` accepts those
# actions, substitutes the arguments, finds the executable through the ament index and starts it
# (a robot's apt ROS does that; tests/ros_nodes/test_node_packaging.py builds the real
# description where launch_ros is).


@pytest.fixture(scope="module")
def installed_launch(install: Path) -> tuple[Any, list[Any]]:
    """The INSTALLED launch file as a module, and its launch description's entities."""
    path = install / PACKAGE / "share" / PACKAGE / "launch" / "aisra.launch.py"
    return load_launch_file(path, "installed_aisra_launch")


def _documented_arguments(module: Any) -> list[str]:
    """The ``names`` of the launch file docstring's "Arguments:" sentence (not its asides)."""
    rest = re.sub(r"\([^)]*\)", "", module.__doc__.split("Arguments:", 1)[1])
    return re.findall(r"``(\w+)``", rest.split(".", 1)[0])


def _node_md_arguments() -> list[str]:
    """The arguments docs/reference/node.md says the launch file takes."""
    text = (REPO / "docs" / "reference" / "node.md").read_text(encoding="utf-8")
    rest = re.sub(r"\([^)]*\)", "", text.split("The launch file takes ", 1)[1])
    return re.findall(r"`(\w+)`", rest.split(".", 1)[0])


def test_the_installed_launch_file_declares_the_documented_arguments(
    install: Path, installed_launch: tuple[Any, list[Any]]
) -> None:
    module, entities = installed_launch
    declared = {
        e.args[0]: e.kwargs["default_value"]
        for e in entities
        if type(e).__name__ == "DeclareLaunchArgument"
    }
    assert list(declared) == _documented_arguments(module)
    assert set(declared) == set(_node_md_arguments())
    share = install / PACKAGE / "share" / PACKAGE
    # params_file: the installed parameter file, found from the installed launch file's place.
    assert Path(declared["params_file"]) == share / "config" / "aisra.yaml"
    assert Path(declared["params_file"]).is_file()
    params = yaml.safe_load((share / "config" / "aisra.yaml").read_text())["/**"]["ros__parameters"]
    # The other defaults leave the node as the parameter file and ROS have it.
    assert declared["model_dir"] == "" and "model_dir" not in params  # set on the command line
    assert declared["use_stamped"] == str(params["use_stamped"]).lower()
    assert (declared["scan_topic"], declared["cmd_vel_topic"]) == ("scan", "cmd_vel")
    assert (declared["namespace"], declared["use_sim_time"]) == ("", "false")


def test_the_installed_launch_file_starts_the_installed_executable(
    install: Path, installed_launch: tuple[Any, list[Any]]
) -> None:
    _, entities = installed_launch
    (node,) = [
        e for e in entities if type(e).__name__ == "Node" and e.kwargs["executable"] == "aisra_node"
    ]

    def conf(e: Any) -> str:
        assert type(e).__name__ == "LaunchConfiguration", e
        return str(e.args[0])

    kw = node.kwargs
    assert (kw["package"], kw["executable"], kw["name"]) == (PACKAGE, "aisra_node", NODE_NAME)
    prefix = install / PACKAGE
    assert os.access(prefix / "lib" / kw["package"] / kw["executable"], os.X_OK)
    entry_points = prefix / SITE / f"{PACKAGE}-0.1.0-py{PY}.egg-info" / "entry_points.txt"
    assert f"{kw['executable']} = ros_nodes.aisra_node:main" in entry_points.read_text()
    assert conf(kw["namespace"]) == "namespace"
    assert [(src, conf(dst)) for src, dst in kw["remappings"]] == [
        ("scan", "scan_topic"),
        ("cmd_vel", "cmd_vel_topic"),
    ]
    file_arg, overrides = kw["parameters"]
    assert conf(file_arg) == "params_file"  # the file first: the launch arguments win over it
    installed = yaml.safe_load((prefix / "share" / PACKAGE / "config" / "aisra.yaml").read_text())
    # the file's, model_dir (left to the command line) and use_sim_time (rclpy declares that)
    known = set(installed["/**"]["ros__parameters"]) | {"model_dir", "use_sim_time"}
    assert set(overrides) <= known, set(overrides) - known
    assert conf(overrides["model_dir"]) == "model_dir"
    for flag in ("use_stamped", "use_sim_time"):  # typed, so "true" reaches the node as a bool
        value = overrides[flag]
        assert type(value).__name__ == "ParameterValue" and value.kwargs == {"value_type": bool}
        assert conf(value.args[0]) == flag


# -- 4. the installed node, driven over DDS ---------------------------------------------------

# Imported here: the test plumbing needs rclpy (in a robot venv: that distribution's).
pytest.importorskip("rclpy")
from harness.client import ScanClient  # noqa: E402
from harness.process import (  # noqa: E402
    EXECUTOR_ENV,
    STAGES_ALONE,
    NodeProcess,
    default_domain_id,
)
from harness.synthetic import canonical_geometry, class_ranges  # noqa: E402

G360 = canonical_geometry(360)
# The rclpy executor the node spins: NodeProcess passes $AISRA_NODE_EXECUTOR on as its
# `executor` parameter (AISRA_NODE_EXECUTOR=events scripts/robot_env.py test ...).
EXECUTOR = os.environ.get(EXECUTOR_ENV, "single")


def installed_node(
    install: Path, log_dir: Path, domain_id: int | None = None, **params: object
) -> NodeProcess:
    """The installed executable with the installed parameter file, on the sector model."""
    prefix = install / PACKAGE
    return NodeProcess(
        domain_id=domain_id,
        command=_sourced(install, str(prefix / "lib" / PACKAGE / "aisra_node")),
        params_file=prefix / "share" / PACKAGE / "config" / "aisra.yaml",
        params={"model_dir": SECTOR_MODEL, **params},
        env=_robot_env(),
        log_dir=log_dir,
    )


@pytest.fixture(scope="module")
def node(install: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[NodeProcess]:
    # the stages this module drives one by one (class velocities, stop zone) alone: the shipped
    # sweep and turn hold off (test_the_installed_defaults_are_the_shipped_ones checks them)
    with installed_node(install, tmp_path_factory.mktemp("ros-log"), **STAGES_ALONE) as n:
        yield n


@pytest.fixture(scope="module")
def client(node: NodeProcess) -> Iterator[ScanClient]:
    with ScanClient() as c:
        c.wait_connected()
        yield c


@pytest.fixture(scope="module")
def policy() -> OnnxPolicy:
    return OnnxPolicy(SECTOR_MODEL)


def scene(name: str, seed: int = 3) -> np.ndarray:
    """A wall at 2.5 m and one obstacle at 0.8 m in ``name``'s sector: the model says ``name``."""
    return class_ranges(name, G360, np.random.default_rng(seed))


def test_ready_line_names_the_model(node: NodeProcess) -> None:
    line = node.wait_ready()
    for part in (
        f"model {SECTOR_MODEL}",
        f"classes {','.join(CLASS_NAMES)}",
        f"sha256 {sha256_file(SECTOR_MODEL / MODEL_ONNX)}",
        "providers CPUExecutionProvider",
        "/scan -> /cmd_vel (Twist)",
        "watchdog 0.5 s",
        f"executor {EXECUTOR};",
    ):
        assert part in line, part
    assert line.endswith("enabled")


@pytest.mark.parametrize("name", CLASS_NAMES)
def test_each_class_scene_gets_its_velocity(
    client: ScanClient, policy: OnnxPolicy, name: str
) -> None:
    reply = client.request(scene(name), G360, timeout=TIMEOUT)
    assert reply.prediction is not None
    assert reply.prediction.class_name == name
    assert reply.prediction.reason == ""
    assert reply.prediction.confidence > 0.98  # 0.99117 without the range noise
    # model.json's velocities, all within the parameter file's clamps (0.22 m/s, 2.84 rad/s).
    assert (reply.command.linear, reply.command.angular) == pytest.approx(
        policy.meta.velocities[name]
    )


def test_a_return_in_the_stop_zone_stops_forward_motion(client: ScanClient) -> None:
    ranges = scene("forward")
    ranges[0] = 0.15  # straight ahead, nearer than stop_distance (0.2 m)
    reply = client.request(ranges, G360, timeout=TIMEOUT)
    assert reply.prediction is not None
    assert reply.prediction.reason == "stop_zone"
    assert reply.command.linear == 0.0


def test_the_installed_defaults_are_the_shipped_ones(install: Path) -> None:
    """The installed parameter file is the schema's: the measured sweep and turn hold on."""
    from aisra.settings import Settings

    installed = install / PACKAGE / "share" / PACKAGE / "config" / "aisra.yaml"
    values = yaml.safe_load(installed.read_text())["/**"]["ros__parameters"]
    assert Settings().with_values(values) == Settings()
    assert (values["clearance_distance"], values["turn_hold"]) == (0.1, 5)


def test_a_live_parameter_acts_on_the_next_scan(client: ScanClient) -> None:
    # forward's obstacle (0.8 m at 8°…32°) lies partly within the ±30° stop sector.
    assert client.set_parameters({"stop_distance": 1.0}) == [(True, "")]
    try:
        reply = client.request(scene("forward"), G360, timeout=TIMEOUT)
        assert reply.prediction is not None and reply.prediction.reason == "stop_zone"
        assert reply.command.linear == 0.0
    finally:
        assert client.set_parameters({"stop_distance": 0.2}) == [(True, "")]
    assert client.request(scene("forward"), G360, timeout=TIMEOUT).command.linear > 0


def test_disengaged_it_predicts_but_does_not_drive(client: ScanClient) -> None:
    assert client.set_enabled(False).message == "disengaged"
    try:
        client.spin(0.2)
        t = time.perf_counter_ns()
        stamp, _ = client.publish_scan(scene("left"), G360)
        assert client.prediction_for(stamp, TIMEOUT).class_name == "left"
        client.spin(0.2)
        assert [c for c in client.commands if c.received_ns > t] == []
    finally:
        assert client.set_enabled(True).message == "engaged"


def test_the_watchdog_stops_the_robot_when_scans_stop(
    node: NodeProcess, client: ScanClient
) -> None:
    moving = client.request(scene("forward"), G360, timeout=TIMEOUT)
    assert moving.command.linear > 0
    mark = len(node.lines)
    zero = client.wait_for(
        lambda: next(
            (c for c in client.commands if c.received_ns > moving.command.received_ns), None
        ),
        SCAN_TIMEOUT + TIMEOUT,
        "the watchdog's zero velocity",
    )
    assert (zero.linear, zero.angular) == (0.0, 0.0)
    assert (zero.received_ns - moving.command.received_ns) / 1e9 >= 0.8 * SCAN_TIMEOUT
    node.wait_for_line("watchdog: no scan on /scan for 0.5 s", TIMEOUT, start=mark)
    assert client.request(scene("forward"), G360, timeout=TIMEOUT).command.linear > 0
    node.wait_for_line("scans resumed", TIMEOUT, start=mark)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_shutdown_publishes_a_zero_velocity(install: Path, tmp_path: Path, signum: int) -> None:
    # A long watchdog timeout: the zero must be the shutdown's, not the watchdog's. Another
    # domain than the module's node, which would answer the scan too.
    domain = 1 + (default_domain_id() + 50) % 100
    node = installed_node(install, tmp_path, domain, scan_timeout=60.0)
    with node, ScanClient(domain_id=domain) as client:
        client.wait_connected()
        moving = client.request(scene("forward"), G360, timeout=TIMEOUT)
        assert moving.command.linear > 0
        assert node.proc is not None
        node.proc.send_signal(signum)  # Ctrl-C, or a service manager stopping it
        assert node.wait_exit(TIMEOUT) == 0
        last = client.wait_for(
            lambda: next(
                (c for c in client.commands if c.received_ns > moving.command.received_ns), None
            ),
            TIMEOUT,
            "the zero velocity at shutdown",
        )
    assert (last.linear, last.angular) == (0.0, 0.0), (client.commands, node.output)
    assert node.count_lines("stopping: publishing a zero velocity") == 1
    assert node.count_lines("Traceback") == 0
