"""The locks (``lock/``, ``scripts/lock.py``) and the dependencies by role (pyproject.toml)."""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest
from packaging.requirements import Requirement

REPO = Path(__file__).resolve().parents[1]


def load_lock_module() -> ModuleType:
    spec = importlib.util.spec_from_file_location("aisra_lock", REPO / "scripts" / "lock.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


lock = load_lock_module()


def pinned(path: Path) -> dict[str, str]:
    """name → version of every pin in a lock."""
    out = {}
    for line in path.read_text().splitlines():
        m = re.match(r"^([A-Za-z0-9][A-Za-z0-9._-]*)(\[[^\]]*\])?==([^ ;\\]+)", line)
        if m:
            out[m.group(1).lower().replace("_", "-")] = m.group(3)
    return out


def test_every_lock_is_compiled_from_the_current_pyproject() -> None:
    assert lock.stale(lock.targets()) == [], "run `make lock`"


def test_a_changed_dependency_makes_its_locks_stale(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    changed = tmp_path / "pyproject.toml"
    text = (REPO / "pyproject.toml").read_text()
    changed.write_text(text.replace('  "pyarrow>=14",\n', '  "pyarrow>=15",\n', 1))
    assert changed.read_text() != text
    monkeypatch.setattr(lock, "PYPROJECT", changed)
    problems = lock.stale(lock.targets())
    names = {Path(p.split(":")[0]).stem for p in problems}
    # the train extra is in every dev and demo lock, not in the robot's
    assert names == {f"{kind}-py{py}" for kind in ("dev", "demo") for py in lock.DEV_PYTHONS}


def test_the_lock_digest_covers_the_constraints_it_was_compiled_with(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    dev = next(t for t in lock.targets() if t.name == "dev-py3.11")
    before = lock.digest(dev)
    repo = tmp_path / "repo"
    (repo / "lock").mkdir(parents=True)
    shutil.copy(REPO / "lock" / "dev-py3.11.txt", repo / "lock")
    (repo / "constraints.txt").write_text("torch==2.12.0\n")
    monkeypatch.setattr(lock, "REPO", repo)
    assert lock.digest(dev) != before


def test_each_pin_lies_within_pyproject_and_the_robot_locks_hold_no_desktop_package() -> None:
    for t in lock.targets():
        pins = pinned(t.lock)
        assert pins, t.lock
        for req in map(Requirement, t.requirements):
            if req.marker and not req.marker.evaluate({"python_version": t.python}):
                continue
            name = req.name.lower().replace("_", "-")
            assert name in pins, f"{t.lock.name}: {name} not pinned"
            assert req.specifier.contains(pins[name], prereleases=True), (t.lock.name, name)
        if t.name.startswith(("robot-", "colcon-")):
            assert not set(pins) & set(lock.DESKTOP), t.name
    floor = pinned(REPO / "lock" / "robot-floor-py3.10.txt")
    base = {Requirement(r).name: Requirement(r) for r in lock.project_requirements([])}
    for name in ("numpy", "onnxruntime"):  # the floor venv is at the declared lower bounds
        lowest = next(s.version for s in base[name].specifier if s.operator == ">=")
        assert floor[name].startswith(lowest), (name, floor[name], lowest)


def test_the_base_install_needs_only_numpy_and_onnxruntime() -> None:
    assert [Requirement(r).name for r in lock.project_requirements([])] == [
        "numpy",
        "onnxruntime",
    ]
    dev = lock.project_requirements(["train", "sim", "ros", "dev"])
    assert {"torch", "pandas", "pillow", "ros-jazzy-rclpy", "pytest"} <= {
        Requirement(r).name for r in dev
    }


@pytest.mark.slow
def test_pip_resolves_the_base_install_without_desktop_packages(tmp_path: Path) -> None:
    """What ``pip install aisra`` brings, resolved by pip from the package index into an empty
    venv (``--dry-run --report``): numpy, onnxruntime and theirs, no desktop library."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    report = tmp_path / "report.json"
    cmd = [str(venv / "bin" / "python"), "-m", "pip", "--disable-pip-version-check", "install"]
    cmd += ["--dry-run", "--quiet", "--report", str(report), str(REPO)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    names = {i["metadata"]["name"].lower() for i in json.loads(report.read_text())["install"]}
    assert {"aisra", "numpy", "onnxruntime"} <= names
    desktop = {*lock.DESKTOP, "pyarrow", "rosbags", "pillow", "onnx", "joblib", "tqdm"}
    assert not names & desktop, sorted(names & desktop)
