#!/usr/bin/env python3
"""The project's locks: every package of every environment pinned, transitive ones included.

    python3 scripts/lock.py           # regenerate every lock (`make lock`)
    python3 scripts/lock.py dev-py3.11 robot-floor-py3.10    # only these
    python3 scripts/lock.py --check   # exit 1 naming each lock whose inputs changed

Each environment is a :class:`Target`: ``lock/NAME.in`` holds what goes in (written here from
``pyproject.toml``'s dependencies and ``scripts/robot_env.py``'s ROS and tool lists), and
``lock/NAME.txt`` what ``uv pip compile`` resolved from it for one Python on linux x86_64, with
the hashes of every file. The first line of a lock is ``# inputs sha256: ...``, the digest of
its ``.in``, its constraints and the options it was compiled with, so a changed dependency with
a stale lock fails ``tests/test_lock.py`` (and ``--check``) until ``make lock`` runs again.

The environments:

- ``dev-pyX.Y`` (3.10, 3.11, 3.12): ``make test``'s venv, every extra (train, sim, ros, dev) and
  the build backend, so ``pip install --no-build-isolation -e .`` uses the pinned setuptools.
- ``demo-pyX.Y``: ``make demo``'s, the ``sim`` extra only, constrained by the dev lock of the
  same Python (the same version of every package both have, so ``make test`` only adds).
- ``robot-jazzy-py3.10``, ``robot-kilted-py3.12``: the robot venvs of ``scripts/robot_env.py``
  (numpy, onnxruntime, ROS from the index, pytest), and ``colcon-pyX.Y`` the build tools
  installed beside them.
- ``robot-floor-py3.10``: the oldest releases the base install allows (uv's
  ``--resolution lowest-direct``: numpy and onnxruntime at pyproject's lower bounds), for the
  test that an exported model loads on the oldest onnxruntime a robot may have.

``constraints.txt`` holds pins that are about this project's machines, not about the code: the
CPU build of torch (``torch==2.13.0+cpu`` from the machine's wheel folder on Python 3.11; PyPI
only has CUDA builds for Linux, so the 3.10 and 3.12 locks name the PyPI build). uv does not read
pip's configuration: the wheel folder is given with ``--find-links`` where it exists.

Standard library only, Python >= 3.10 (``tomli`` on 3.10, as pytest brings); needs ``uv``.
"""

from __future__ import annotations

import argparse
import hashlib
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import robot_env  # the ROS and tool lists of the robot venvs (this folder)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

REPO = Path(__file__).resolve().parents[1]
LOCK_DIR = REPO / "lock"
PYPROJECT = REPO / "pyproject.toml"
CONSTRAINTS = REPO / "constraints.txt"
WHEELS = Path("/opt/wheels")  # the machine's wheel folder (pip's find-links here)
PLATFORM = "x86_64-manylinux_2_28"
DEV_PYTHONS = ("3.10", "3.11", "3.12")
DIGEST_PREFIX = "# inputs sha256: "
# Packages that are desktop-only: never in the base install nor in a robot lock.
DESKTOP = ("torch", "dask", "distributed", "pandas", "scikit-learn", "scipy", "matplotlib")


@dataclass(frozen=True)
class Target:
    """One locked environment: its requirements, Python and how uv resolves it."""

    name: str
    python: str
    requirements: tuple[str, ...]
    constrained_by: tuple[str, ...] = ()  # files under the repository: constraints.txt, locks
    options: tuple[str, ...] = field(default=())  # extra uv options (e.g. the resolution)

    @property
    def inputs(self) -> Path:
        return LOCK_DIR / f"{self.name}.in"

    @property
    def lock(self) -> Path:
        return LOCK_DIR / f"{self.name}.txt"


def pyproject() -> dict:
    with PYPROJECT.open("rb") as f:
        return tomllib.load(f)


def project_requirements(extras: list[str]) -> list[str]:
    """pyproject's base dependencies plus those of ``extras``, self-references (``aisra[x]``)
    expanded, in the order they are written."""
    project = pyproject()["project"]
    name = project["name"]
    optional = project.get("optional-dependencies", {})
    out = list(project["dependencies"])
    todo, seen = list(extras), set()
    while todo:
        extra = todo.pop(0)
        if extra in seen:
            continue
        if extra not in optional:
            raise SystemExit(f"{PYPROJECT}: no extra {extra!r}")
        seen.add(extra)
        for req in optional[extra]:
            own = re.fullmatch(rf"{re.escape(name)}\[([\w,\s-]+)\]", req.strip())
            if own:
                todo += [e.strip() for e in own.group(1).split(",")]
            elif req not in out:
                out.append(req)
    return out


def build_requirements() -> list[str]:
    return list(pyproject()["build-system"]["requires"])


def targets() -> list[Target]:
    """Every locked environment, a dev lock before the demo lock it constrains."""
    out: list[Target] = []
    for py in DEV_PYTHONS:
        dev = ["pip", *build_requirements(), *project_requirements(["train", "sim", "ros", "dev"])]
        out.append(Target(f"dev-py{py}", py, tuple(dev), ("constraints.txt",)))
        out.append(
            Target(
                f"demo-py{py}",
                py,
                tuple(["pip", *build_requirements(), *project_requirements(["sim"])]),
                ("constraints.txt", f"lock/dev-py{py}.txt"),
            )
        )
    base = project_requirements([])
    for distro, py in robot_env.ROBOT_VENVS:
        reqs = ["pip", *base, *robot_env.ros_requirements(distro), *robot_env.TEST_TOOLS]
        out.append(Target(f"robot-{distro}-py{py}", py, tuple(reqs)))
    for py in sorted({py for _, py in robot_env.ROBOT_VENVS}):
        out.append(Target(f"colcon-py{py}", py, tuple(robot_env.BUILD_TOOLS)))
    floor = (*base, *robot_env.TEST_TOOLS)  # lowest-direct would take the oldest pip too
    out.append(
        Target(
            f"robot-floor-py{robot_env.FLOOR_PYTHON}",
            robot_env.FLOOR_PYTHON,
            floor,
            options=("--resolution", "lowest-direct"),
        )
    )
    return out


def inputs_text(t: Target) -> str:
    head = f"# {t.name}: what goes into lock/{t.name}.txt (written by scripts/lock.py)\n"
    return head + "".join(f"{r}\n" for r in t.requirements)


def digest(t: Target) -> str:
    """What the lock was compiled from: its inputs, its constraint files, Python and options."""
    h = hashlib.sha256()
    h.update(inputs_text(t).encode())
    for c in t.constrained_by:  # a regenerated dev lock makes its demo lock stale too
        path = REPO / c
        h.update(f"\0{c}\0".encode() + (path.read_bytes() if path.is_file() else b""))
    h.update(f"\0{t.python}\0{PLATFORM}\0{' '.join(t.options)}".encode())
    return h.hexdigest()


def recorded_digest(lock: Path) -> str | None:
    if not lock.is_file():
        return None
    first = lock.read_text().split("\n", 1)[0]
    return first[len(DIGEST_PREFIX) :] if first.startswith(DIGEST_PREFIX) else None


def stale(ts: list[Target]) -> list[str]:
    """Why each lock of ``ts`` does not match its inputs (empty: all current)."""
    out = []
    for t in ts:
        if not t.inputs.is_file() or t.inputs.read_text() != inputs_text(t):
            out.append(f"{t.inputs.relative_to(REPO)}: differs from what pyproject.toml gives")
        elif recorded_digest(t.lock) != digest(t):
            out.append(f"{t.lock.relative_to(REPO)}: not compiled from its current inputs")
    return out


def uv() -> str:
    here = Path(sys.executable).parent / "uv"
    found = str(here) if here.exists() else shutil.which("uv")
    if not found:
        raise SystemExit("uv not found: pip install uv (the dev extra has it)")
    return found


def compile_lock(t: Target, upgrade: bool = False, quiet: bool = False) -> None:
    """``uv pip compile`` ``t``: the pins of its current lock are kept where they still fit,
    unless ``upgrade`` (then every package takes the newest release its ranges allow)."""
    LOCK_DIR.mkdir(exist_ok=True)
    t.inputs.write_text(inputs_text(t))
    rel = t.inputs.relative_to(REPO)
    out = t.lock.relative_to(REPO)
    cmd = [uv(), "pip", "compile", str(rel), "-o", str(out), "--quiet"]
    cmd += ["--python-version", t.python, "--python-platform", PLATFORM]
    cmd += ["--generate-hashes", "--no-header", *t.options]
    if upgrade:
        cmd.append("--upgrade")
    for c in t.constrained_by:
        cmd += ["-c", c]
    if WHEELS.is_dir():
        cmd += ["--find-links", str(WHEELS)]
    if not quiet:
        print("$", " ".join(cmd[1:]), flush=True)
    code = subprocess.run(cmd, cwd=REPO).returncode
    if code != 0:
        raise SystemExit(f"{out}: uv pip compile failed ({code})")
    body = t.lock.read_text()
    body = "".join(line + "\n" for line in body.splitlines() if not line.startswith("--find-links"))
    header = (
        f"{DIGEST_PREFIX}{digest(t)}\n"
        f"# {t.name}: Python {t.python} on linux x86_64. Made by `make lock` (scripts/lock.py),\n"
        f"# from lock/{t.name}.in; do not edit.\n"
    )
    tmp = t.lock.with_suffix(".tmp")
    tmp.write_text(header + body)
    tmp.replace(t.lock)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", help="locks to regenerate (default: all)")
    parser.add_argument("--check", action="store_true", help="only say which locks are stale")
    parser.add_argument(
        "--upgrade", action="store_true", help="take the newest allowed releases, not the pins"
    )
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    ts = targets()
    known = {t.name for t in ts}
    unknown = [n for n in args.names if n not in known]
    if unknown:
        parser.error(f"unknown lock {', '.join(unknown)}: one of {', '.join(sorted(known))}")
    chosen = [t for t in ts if not args.names or t.name in args.names]
    if args.check:
        problems = stale(chosen)
        for p in problems:
            print(f"{p}: run `make lock`", file=sys.stderr)
        return 1 if problems else 0
    for t in chosen:
        compile_lock(t, args.upgrade, args.quiet)
    return 0


if __name__ == "__main__":
    sys.exit(main())
