#!/usr/bin/env python3
"""The robot's Python environment from the package index, and its aarch64 wheels.

    python3 scripts/robot_env.py venv --distro jazzy --python 3.10   # prints the venv's python
    python3 scripts/robot_env.py requirements --distro kilted --python 3.12  # its pins
    python3 scripts/robot_env.py test --distro floor                 # the oldest numpy + ort
    python3 scripts/robot_env.py test --distro kilted --python 3.12  # the robot's tests in it
    AISRA_NODE_EXECUTOR=events python3 scripts/robot_env.py test --distro kilted --python 3.12
    python3 scripts/robot_env.py wheels                              # aarch64 wheels for all

``venv`` makes ``ROOT/<distro>-py<X.Y>/`` (ROOT: ``$AISRA_ROBOT_ROOT`` or ``.venv-robot/`` in the
repository) holding only what the node needs at run time: numpy, onnxruntime and ROS
``<distro>``'s rclpy and message packages (the ``ros-<distro>-*`` wheels), plus pytest to run
the node's tests in it. No torch, pandas, scikit-learn, scipy, matplotlib. It installs from its
lock, ``lock/robot-<distro>-py<X.Y>.txt`` (``scripts/lock.py`` writes it from the lists below
and pyproject's base dependencies), with pip's ``--require-hashes``. ``--distro floor`` is the
core alone (no ROS, no colcon) on the oldest numpy and onnxruntime pyproject allows
(``lock/robot-floor-py3.10.txt``): ``test`` runs the core's tests there. colcon
(``colcon-common-extensions``, ``lock/colcon-py<X.Y>.txt``) goes beside it with
``pip install --target ROOT/colcon-py<X.Y>``:
a build tool, not part of the venv; run it as ``PYTHONPATH=ROOT/colcon-py<X.Y>
ROOT/<distro>-py<X.Y>/bin/python -m colcon build``, so the executables it installs start with the
venv's interpreter, as apt's colcon and ``/usr/bin/python3`` do on a robot. A stamp holding the
locks makes a second run reuse the venv; ``--force`` rebuilds it.

``test`` makes (or reuses) the venv and runs :data:`ROBOT_TESTS` in it with pytest: the colcon
build, install tree and DDS run of ``tests/robot/test_robot_install.py``, and the node's own tests
that need nothing but the robot's libraries (safety layer, policy, parameters, messages). Extra
arguments go to pytest. ``AISRA_NODE_EXECUTOR`` (``single`` or ``events``) passes through: the
harness starts every node with it as the ``executor`` parameter.

``wheels`` resolves the locked pins of the robot venvs for aarch64 (``pip download --platform
manylinux_2_XX_aarch64 --only-binary=:all: --python-version 3.10|3.12``): Ubuntu 22.04's glibc
2.35 with Python 3.10 (JetPack 6, where ROS Humble comes from apt and only numpy and
onnxruntime come from pip) and Ubuntu 24.04's glibc 2.39 with Python 3.12 (JetPack 7 or a Noble
container; also the Jazzy and Kilted wheels, for a robot that takes ROS from pip). It prints one
line per case and the wheels chosen, and exits 1 if numpy or onnxruntime has none (the ROS
wheels on the package index are x86_64 only: on an ARM robot ROS comes from apt; those cases
print ``none`` and do not fail).

Standard library only; any Python >= 3.10.
"""

from __future__ import annotations

import argparse
import glob
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LOCK_DIR = REPO / "lock"
# The ROS packages the node imports (rclpy brings rcl_interfaces, builtin_interfaces,
# rosgraph_msgs), and the DDS layer. visualization-msgs: ~/markers (ros_nodes.markers);
# lifecycle-msgs: the managed node's transitions (ros_nodes.lifecycle_node).
ROS_PACKAGES = [
    "rclpy",
    "sensor-msgs",
    "geometry-msgs",
    "std-srvs",
    "diagnostic-msgs",
    "visualization-msgs",
    "lifecycle-msgs",
    "rmw-fastrtps-cpp",
]
TEST_TOOLS = ["pytest>=8", "pytest-timeout>=2.2"]
# colcon for ament_python packages; setuptools because Python 3.12's venv has none and
# `setup.py install` needs it (apt's python3-setuptools on a robot).
BUILD_TOOLS = ["colcon-common-extensions", "setuptools"]
DISTROS = ("jazzy", "kilted")
# The robot venvs that have a lock (scripts/lock.py): (distro, Python).
ROBOT_VENVS = (("jazzy", "3.10"), ("kilted", "3.12"))
# The floor venv: numpy and onnxruntime at the lowest releases pyproject allows, no ROS.
FLOOR = "floor"
FLOOR_PYTHON = "3.10"
# Libraries of the desktop side that must never be in the robot's environment.
DESKTOP = ("torch", "pandas", "scikit-learn", "scipy", "matplotlib")
# The tests that run in a robot venv (from the repository root, with its pytest settings).
ROBOT_TESTS = [
    "tests/robot/test_robot_install.py",
    "tests/aisra/test_control.py",
    "tests/aisra/test_pipeline.py",
    "tests/aisra/test_policy.py",
    "tests/aisra/test_scan.py",
    "tests/aisra/test_labels.py",
    "tests/aisra/test_invalid_value.py",
    "tests/ros_nodes/test_node_params.py",
    "tests/ros_nodes/test_node_stats.py",
    "tests/ros_nodes/test_node_prediction.py",
    "tests/ros_nodes/test_node_packaging.py",
    "tests/ros_nodes/test_node_executor.py",
    "tests/aisra/test_safety_geometry.py",
    "tests/ros_nodes/test_node_markers.py",  # visualization_msgs
    "tests/ros_nodes/test_marker_cdr.py",
    "tests/ros_nodes/test_node_lifecycle.py",  # lifecycle_msgs, rclpy.lifecycle
    "tests/ros_nodes/test_node_launch_options.py",
]
# What runs in the floor venv: the core's tests (no ROS there).
FLOOR_TESTS = [t for t in ROBOT_TESTS if t.startswith("tests/aisra/")]
# (label, Python version, highest glibc): the targets of `wheels`.
AARCH64_TARGETS = [
    ("JetPack 6 (Ubuntu 22.04, Humble from apt)", "3.10", 35),
    ("JetPack 7 / Noble (Ubuntu 24.04)", "3.12", 39),
]


def root_dir() -> Path:
    return Path(os.environ.get("AISRA_ROBOT_ROOT") or REPO / ".venv-robot")


def ros_requirements(distro: str) -> list[str]:
    if distro not in DISTROS:
        raise SystemExit(f"unknown distro {distro!r}: one of {', '.join(DISTROS)}")
    return [f"ros-{distro}-{p}" for p in ROS_PACKAGES]


def lock_file(name: str) -> Path:
    """``lock/NAME.txt`` (made by scripts/lock.py); exits saying which exist when it does not."""
    path = LOCK_DIR / f"{name}.txt"
    if not path.is_file():
        have = ", ".join(sorted(p.stem for p in LOCK_DIR.glob("*.txt"))) or "none"
        raise SystemExit(f"{path}: no such lock (have: {have}); add it to scripts/lock.py")
    return path


def robot_lock(distro: str, version: str) -> Path:
    """The lock of the robot venv ``distro`` (or :data:`FLOOR`) on Python ``version``."""
    if distro != FLOOR:
        ros_requirements(distro)  # a known distro
    return lock_file(f"robot-{distro}-py{version}")


def pins(lock: Path) -> list[str]:
    """The ``name==version`` lines of ``lock``, without their hashes and markers."""
    out = []
    for line in lock.read_text().splitlines():
        if line and not line[0].isspace() and not line.startswith("#") and "==" in line:
            out.append(line.split(";")[0].split(" ")[0].strip())
    return out


def find_python(version: str | None) -> str:
    """An interpreter of ``version`` ("3.10"): on PATH, else pyenv's; None: this one."""
    if not version:
        return sys.executable
    candidates = [shutil.which(f"python{version}")]
    pyenv = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv"))
    candidates += sorted(glob.glob(str(pyenv / "versions" / f"{version}.*" / "bin" / "python3")))
    for exe in candidates:
        if not exe:
            continue
        out = subprocess.run(
            [exe, "-c", "import sys, venv; print('%d.%d' % sys.version_info[:2])"],
            capture_output=True,
            text=True,
        )
        if out.returncode == 0 and out.stdout.strip() == version:
            return exe
    raise SystemExit(f"no Python {version} found (on PATH or under {pyenv}/versions)")


def run(cmd: list[str], log: Path) -> None:
    """Run ``cmd``, appending its output to ``log``; exit with its tail on failure."""
    with log.open("a") as f:
        f.write("$ " + " ".join(cmd) + "\n")
        f.flush()
        code = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT).returncode
    if code != 0:
        lines = [
            line
            for line in log.read_text().splitlines()
            if not line.startswith("WARNING: Location")  # this machine's pip.conf noise
        ]
        tail = "\n".join(lines[-15:])
        raise SystemExit(f"failed ({code}): {' '.join(cmd)}\n{tail}")


def make_venv(distro: str, python: str | None, force: bool = False) -> Path:
    """The robot venv of ``distro`` (made or reused) from its lock, and colcon beside it from
    its own (not for :data:`FLOOR`, which runs no node); its python."""
    exe = find_python(python)
    version = subprocess.run(
        [exe, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    root = root_dir()
    venv = root / f"{distro}-py{version}"
    colcon = root / f"colcon-py{version}"
    lock = robot_lock(distro, version)
    colcon_lock = None if distro == FLOOR else lock_file(f"colcon-py{version}")
    wanted = lock.read_text() + "--\n" + (colcon_lock.read_text() if colcon_lock else "")
    stamp = venv / ".aisra-robot-stamp"
    py = venv / "bin" / "python"
    if not force and stamp.is_file() and stamp.read_text() == wanted and py.exists():
        return py
    root.mkdir(parents=True, exist_ok=True)
    for d in (venv, colcon):
        shutil.rmtree(d, ignore_errors=True)
    log = root / f"{distro}-py{version}.log"
    log.write_text("")
    run([exe, "-m", "venv", str(venv)], log)
    pip = [str(py), "-m", "pip", "--disable-pip-version-check", "install", "--quiet"]
    run([*pip, "--require-hashes", "-r", str(lock)], log)
    if colcon_lock:
        run([*pip, "--require-hashes", "--target", str(colcon), "-r", str(colcon_lock)], log)
    stamp.write_text(wanted)
    return py


def colcon_path(py: Path) -> Path:
    """The colcon --target folder beside the venv whose python is ``py``."""
    version = py.parent.parent.name.rsplit("-py", 1)[1]
    return py.parent.parent.parent / f"colcon-py{version}"


def clean_environment() -> dict[str, str]:
    """This environment without what another venv's ROS wheels or a sourced ROS put in it.

    The ROS wheels' start-up hook (``ros_wheels_bootstrapper.pth``) sets ``LD_LIBRARY_PATH`` to
    its venv's libraries and marks that done; a child in another venv would load those.
    """
    env = dict(os.environ)
    for k in ("PYTHONPATH", "VIRTUAL_ENV", "_ROS_WHEELS_BOOTSTRAP_COMPLETE", "AMENT_PREFIX_PATH"):
        env.pop(k, None)
    here = sys.prefix + os.sep
    parts = [p for p in env.pop("LD_LIBRARY_PATH", "").split(os.pathsep) if p]
    parts = [p for p in parts if not (p + os.sep).startswith(here)]
    if parts:
        env["LD_LIBRARY_PATH"] = os.pathsep.join(parts)
    return env


def run_tests(distro: str, python: str | None, pytest_args: list[str]) -> int:
    """``test``: the robot's tests in the robot venv of ``distro``; pytest's exit status."""
    py = make_venv(distro, python)
    env = clean_environment()
    env.update(AISRA_ROBOT_COLCON=str(colcon_path(py)), AISRA_ROBOT_DISTRO=distro)
    env["PATH"] = f"{py.parent}{os.pathsep}{env.get('PATH', '')}"
    tests = FLOOR_TESTS if distro == FLOOR else ROBOT_TESTS
    cmd = [str(py), "-m", "pytest", "-p", "no:cacheprovider", *tests, *pytest_args]
    print("$", " ".join(cmd), flush=True)
    return subprocess.run(cmd, cwd=REPO, env=env).returncode


def aarch64_platforms(max_glibc: int) -> list[str]:
    """Every manylinux tag a glibc-``max_glibc`` aarch64 system accepts (pip needs them all)."""
    return ["manylinux2014_aarch64"] + [
        f"manylinux_2_{minor}_aarch64" for minor in range(17, max_glibc + 1)
    ]


def check_wheels(pip_python: str) -> int:
    """``wheels``: resolve each target's requirements for aarch64; 0 if all resolve."""
    cases: list[tuple[str, str, int, list[str], bool]] = []
    for label, version, glibc in AARCH64_TARGETS:
        locked = [(d, robot_lock(d, py)) for d, py in ROBOT_VENVS if py == version]
        runtime = [p for p in pins(locked[0][1]) if p.split("==")[0] in ("numpy", "onnxruntime")]
        cases.append((f"{label}: numpy + onnxruntime", version, glibc, runtime, True))
        for distro, lock in locked:
            reqs = pins(lock)
            cases.append((f"{label}: ROS {distro} from pip", version, glibc, reqs, False))
    failed = 0
    for label, version, glibc, reqs, required in cases:
        with tempfile.TemporaryDirectory() as d:
            cmd = [pip_python, "-m", "pip", "--disable-pip-version-check", "download", "-q"]
            cmd += ["-d", d, "--only-binary=:all:", "--python-version", version]
            cmd += ["--implementation", "cp"]
            for p in aarch64_platforms(glibc):
                cmd += ["--platform", p]
            out = subprocess.run([*cmd, *reqs], capture_output=True, text=True)
            wheels = sorted(os.listdir(d))
        arch = [w for w in wheels if "aarch64" in w]
        if out.returncode == 0:
            print(f"ok   Python {version}, glibc 2.{glibc} aarch64, {label}: {len(wheels)} wheels")
            for w in arch:
                if any(w.startswith(n) for n in ("numpy-", "onnxruntime-", "ros_rclpy-")):
                    print(f"       {w}")
        else:
            failed += required
            err = [
                line
                for line in out.stderr.splitlines()
                if line.startswith("ERROR") and "Location" not in line
            ]
            word = "FAIL" if required else "none"
            print(f"{word} Python {version}, glibc 2.{glibc} aarch64, {label}: {' '.join(err[:1])}")
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    floor_help = f"{FLOOR}: no ROS, numpy and onnxruntime at their lowest allowed releases"
    sub = parser.add_subparsers(dest="command", required=True)
    v = sub.add_parser("venv", help="make (or reuse) the robot venv; print its python")
    v.add_argument("--distro", choices=(*DISTROS, FLOOR), default="jazzy", help=floor_help)
    v.add_argument("--python", help="e.g. 3.10 (default: this interpreter)")
    v.add_argument("--force", action="store_true", help="rebuild even if up to date")
    r = sub.add_parser("requirements", help="print the robot venv's pins (from its lock)")
    r.add_argument("--distro", choices=(*DISTROS, FLOOR), default="jazzy", help=floor_help)
    r.add_argument("--python", help="e.g. 3.10")
    t = sub.add_parser("test", help="run the robot's tests in the robot venv")
    t.add_argument("--distro", choices=(*DISTROS, FLOOR), default="jazzy", help=floor_help)
    t.add_argument("--python", help="e.g. 3.10 (default: this interpreter)")
    sub.add_parser("wheels", help="check aarch64 wheels of every robot-side pip dependency")
    args, extra = parser.parse_known_args(argv)
    if args.command in ("venv", "test") and args.distro == FLOOR and args.python is None:
        args.python = FLOOR_PYTHON
    if extra and args.command != "test":
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    if args.command == "venv":
        py = make_venv(args.distro, args.python, args.force)
        print(py)
        if args.distro != FLOOR:
            print(colcon_path(py))
    elif args.command == "test":
        return run_tests(args.distro, args.python, extra)
    elif args.command == "requirements":
        print("\n".join(pins(robot_lock(args.distro, args.python or FLOOR_PYTHON))))
    else:
        return check_wheels(sys.executable)
    return 0


if __name__ == "__main__":
    sys.exit(main())
