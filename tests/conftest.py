"""Fixtures shared by the whole suite."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
REAL_DATA = REPO.parent / "shared" / "data" / "real"


@pytest.fixture
def real_bag():
    """Path of a recording in ../shared/data/real/, or a clean skip where it is absent."""

    def get(name: str) -> Path:
        path = REAL_DATA / name
        if not path.exists():
            pytest.skip(f"real recording {name} not found in {REAL_DATA} (no ../shared here)")
        return path

    return get


@pytest.fixture(scope="session")
def robot_venv():
    """Make (or reuse) a robot venv of ``scripts/robot_env.py`` from its lock; its python.

    The test skips, saying why, when the venv cannot be made (no package index, no such
    Python); ``AISRA_REQUIRE_ROBOT=1`` makes that a failure.
    """

    def make(distro: str, python: str) -> Path:
        t0 = time.monotonic()
        script = REPO / "scripts" / "robot_env.py"
        cmd = [sys.executable, str(script), "venv", "--distro", distro, "--python", python]
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        if out.returncode != 0:
            why = f"robot venv {distro}-py{python} could not be made: {out.stderr.strip()[-600:]}"
            if os.environ.get("AISRA_REQUIRE_ROBOT") == "1":
                pytest.fail(why)
            pytest.skip(why)
        print(f"robot venv {distro}-py{python}: {time.monotonic() - t0:.0f} s")
        return Path(out.stdout.splitlines()[0])

    return make
