#!/usr/bin/env python3
"""The robot core on an emulated arm64 Debian: its tests, and the same answers as on x86.

    .venv/bin/python scripts/robot_arm.py                       # build (or reuse), test, compare
    .venv/bin/python scripts/robot_arm.py --force               # rebuild the cached environment
    .venv/bin/python scripts/robot_arm.py --qemu bookworm       # bookworm's qemu 7.2 (ort 1.27)
    .venv/bin/python scripts/robot_arm.py --onnxruntime 1.26.0  # another emulated onnxruntime
    .venv/bin/python scripts/robot_arm.py --cpu max             # qemu's every-feature core
    .venv/bin/python scripts/robot_arm.py -- -k preprocess      # extra arguments go to pytest

The environment is cached under ``ROOT/arm64/`` (ROOT: ``$AISRA_ROBOT_ROOT`` or ``.venv-robot/``
in the repository, as ``scripts/robot_env.py``), each part with a stamp saying how it was made;
a second run reuses them and needs no network:

- ``rootfs/``: Debian bookworm arm64 from the Debian mirror that this machine's apt sources name
  (``debootstrap --foreign --arch=arm64 --include=python3 bookworm rootfs MIRROR``). The foreign
  first stage unpacks only the required packages; the base ones (python3 among them) are then
  unpacked from its own downloads with ``dpkg-deb``. No second stage, no chroot, no binfmt: the
  interpreter runs as ``qemu-aarch64 -L rootfs rootfs/usr/bin/python3.11``.
- ``qemu/``: ``qemu-aarch64`` out of bookworm-backports' ``qemu-user`` package (a static
  binary), fetched from the same mirror with a private apt list (``apt/``) and unpacked there;
  the machine's apt sources and installed packages are left as they are.
- ``site/py<X.Y>-onnxruntime<V>-numpy<V>/``: the aarch64 wheels of numpy, onnxruntime, pytest
  and pytest-timeout for the root's Python (``pip install --target ... --platform
  manylinux2014_aarch64 --platform manylinux_2_17..<glibc>_aarch64 --only-binary=:all:
  --python-version 3.11 --implementation cp``), given to the emulated interpreter with the
  repository through ``PYTHONPATH``.

Why bookworm-backports' qemu: bookworm's own ``qemu-user-static`` (7.2) kills onnxruntime 1.28
and later (1.28.0 to 1.32.0 tried) at import with a segmentation fault, whichever ``-cpu`` it
emulates (cortex-a57/a72/a76, neoverse-n1, a64fx tried), while 1.27.0 and 1.26.0 import and
run; qemu 10.0 from bookworm-backports (Debian's own archive) runs the newest (1.32). So the
emulated onnxruntime defaults to the dev venv's version, the same on both sides.
``--qemu bookworm`` uses bookworm's qemu-user-static (installed with apt if missing) and then
defaults to onnxruntime :data:`NEWEST_ORT_ON_QEMU72`; ``--onnxruntime VERSION`` overrides either
default. Where the emulated version differs from the dev venv's, the x86 side runs the same
version from a ``--target`` folder (``x86/``) when it can, and the parity line says which ran.

Why ``-cpu cortex-a76`` (:data:`CPU`, ``--cpu`` to change): it is a robot's core (Raspberry Pi
5; Jetson Orin's Cortex-A78AE is the same ARMv8.2 class, without SVE or SME). qemu's default
``max`` core has SME and SVE2 as well, and onnxruntime then takes other aarch64 GEMM kernels:
the MLP's hidden layer differs from x86's by up to 1.2e-5 and its probabilities by 1.3e-6, over
the 1e-6 bound (both sides are then 2.6e-6 and 3.5e-6 from a float64 evaluation: float32
rounding in another summation order, not an emulator fault). On cortex-a76 (also neoverse-n1,
cortex-a57, neoverse-v1) the hidden layer is bit-identical to x86's and the probabilities
differ by at most 2.4e-7 (the softmax's exp).

Checks, one line each, then the total wall time; the exit status is 1 if any failed:

1. ``env``: the arm64 environment (Debian, Python, glibc, qemu, numpy, onnxruntime).
2. ``tests``: :data:`ARM_TESTS` (the robot core's tests that need only numpy and onnxruntime)
   under emulation, with ``-p no:cacheprovider``; those needing a desktop package (onnx, torch)
   skip themselves, and :data:`DESELECTED` are left out (why is beside each).
3. ``parity``: models exported by the project's own exporters in the dev venv (aisra-train's MLP
   pipeline on synthetic scenes with a fixed seed, :func:`training.temporal_export`'s ESN step
   graph, the committed hand-weighted fixture, and ``demo_out/model_round2`` where it exists)
   are run by :class:`aisra.policy.OnnxPolicy` over the same :data:`N_SCANS` raw scans from
   :mod:`harness.synthetic` (class scenes on the LDS-01 grid, and room scans of a 720-beam
   scanner with dropped returns, resampled by the policy's preprocessing), scan by scan as the
   node does (a stateful model carries its state), on x86 and on the emulated arm64. Each model
   must give the same class on every scan and probabilities within :data:`PROB_TOLERANCE`.

``apt-get`` runs only when debootstrap (or, with ``--qemu bookworm``, qemu-user-static) is
missing, after one ``apt-get update``; it needs root, as debootstrap does. The host side is the
standard library only (any Python >= 3.10); the dev venv's interpreter runs the exporter.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import re
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
SUITE = "bookworm"
ARCH = "arm64"
QEMU_SOURCES = {"backports": f"{SUITE}-backports", "bookworm": SUITE}
# The newest onnxruntime whose aarch64 wheel imports under bookworm's qemu-user-static 7.2
# (1.28.0 to 1.32.0 die with SIGSEGV at import there; backports' qemu 10.0 runs 1.32.0).
NEWEST_ORT_ON_QEMU72 = "1.27.0"
# The core emulated: a Raspberry Pi 5's (ARMv8.2; Jetson Orin's Cortex-A78AE is of the same
# class), not qemu's default "max", whose SVE/SME send onnxruntime down kernels no robot runs.
CPU = "cortex-a76"
TEST_TOOLS = ["pytest>=8", "pytest-timeout>=2.2"]
DEFAULT_KEYRING = "/usr/share/keyrings/debian-archive-keyring.gpg"
# The robot core's tests that need only numpy, onnxruntime and harness.synthetic. Left out:
# test_policy_export, test_adaptive_policy, test_stateful_policy (torch at module level: they would
# only skip) and test_control_reconfigure (harness.models needs torch: errors, not skips).
ARM_TESTS = [
    "tests/aisra/test_policy.py",
    "tests/aisra/test_scan.py",
    "tests/aisra/test_labels.py",
    "tests/aisra/test_control.py",
    "tests/aisra/test_pipeline.py",
    "tests/aisra/test_invalid_value.py",
    "tests/aisra/test_atomic.py",
    "tests/aisra/test_cli.py",
    "tests/aisra/test_clearance.py",
    "tests/aisra/test_forward.py",
    "tests/aisra/test_front_blind.py",
    "tests/aisra/test_mounting.py",
    "tests/aisra/test_rls.py",
    "tests/aisra/test_turn_hold.py",
]
DESELECTED = {
    "tests/aisra/test_clearance.py::test_it_costs_microseconds_per_scan": (
        "a wall-clock bound (< 1 ms a scan), not met under an emulator"
    ),
}
N_SCANS = 300  # half class scenes (LDS-01, 360 beams), half room scans (720 beams, dropouts)
PROB_TOLERANCE = 1e-6
TIMEOUT = {"apt": 900, "debootstrap": 1800, "pip": 1200, "tests": 1800, "policy": 1200}


def root_dir() -> Path:
    return Path(os.environ.get("AISRA_ROBOT_ROOT") or REPO / ".venv-robot")


def arm_dir() -> Path:
    return root_dir() / "arm64"


# -- pure parts ----------------------------------------------------------------------------


@dataclass(frozen=True)
class AptSource:
    uri: str
    suites: tuple[str, ...]
    components: tuple[str, ...]
    signed_by: str | None = None


def parse_sources(text: str, deb822: bool) -> list[AptSource]:
    """The ``deb`` entries of an apt sources file (one-line ``.list`` or deb822 ``.sources``)."""
    out: list[AptSource] = []
    if deb822:
        for stanza in re.split(r"\n\s*\n", text):
            fields: dict[str, str] = {}
            for line in stanza.splitlines():
                if line.startswith("#") or ":" not in line or line[0].isspace():
                    continue
                key, value = line.split(":", 1)
                fields[key.strip().lower()] = value.strip()
            if "deb" not in fields.get("types", "").split():
                continue
            if fields.get("enabled", "yes").lower() == "no":
                continue
            for uri in fields.get("uris", "").split():
                out.append(
                    AptSource(
                        uri.rstrip("/"),
                        tuple(fields.get("suites", "").split()),
                        tuple(fields.get("components", "").split()),
                        fields.get("signed-by"),
                    )
                )
        return out
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line.startswith("deb "):
            continue
        options: dict[str, str] = {}
        m = re.match(r"deb\s+\[([^\]]*)\]\s+(.*)", line)
        if m:
            for opt in m.group(1).split():
                if "=" in opt:
                    k, v = opt.split("=", 1)
                    options[k] = v
            rest = m.group(2).split()
        else:
            rest = line.split()[1:]
        if len(rest) >= 2:
            out.append(
                AptSource(
                    rest[0].rstrip("/"), (rest[1],), tuple(rest[2:]), options.get("signed-by")
                )
            )
    return out


def debian_mirror(sources: Iterable[AptSource], suite: str = SUITE) -> AptSource:
    """The Debian archive among ``sources``: the first entry of ``suite`` with ``main``."""
    for s in sources:
        if suite in s.suites and "main" in s.components:
            return s
    raise SystemExit(
        f"no apt source of Debian {suite} main in /etc/apt (pass --mirror URL of a Debian mirror)"
    )


def system_sources(etc: Path = Path("/etc/apt")) -> list[AptSource]:
    files = [etc / "sources.list", *sorted((etc / "sources.list.d").glob("*"))]
    out: list[AptSource] = []
    for f in files:
        if f.is_file() and f.suffix in (".list", ".sources"):
            out += parse_sources(f.read_text(errors="replace"), f.suffix == ".sources")
    return out


def apt_candidate(policy_output: str) -> str | None:
    """The ``Candidate:`` version in ``apt-cache policy`` output (None for none)."""
    m = re.search(r"^\s*Candidate:\s*(\S+)", policy_output, re.MULTILINE)
    return None if not m or m.group(1) == "(none)" else m.group(1)


def aarch64_platforms(glibc_minor: int) -> list[str]:
    """Every manylinux tag that an aarch64 glibc 2.``glibc_minor`` accepts (pip needs each)."""
    return ["manylinux2014_aarch64"] + [
        f"manylinux_2_{minor}_aarch64" for minor in range(17, glibc_minor + 1)
    ]


def guest_requirements(numpy: str, onnxruntime: str) -> list[str]:
    return [f"numpy=={numpy}", f"onnxruntime=={onnxruntime}", *TEST_TOOLS]


def pip_target_command(
    python: str, target: Path, python_version: str, glibc_minor: int, requirements: Sequence[str]
) -> list[str]:
    """``pip install --target`` of the aarch64 wheels of ``requirements`` for that Python."""
    cmd = [python, "-m", "pip", "--disable-pip-version-check", "install", "--quiet"]
    cmd += ["--target", str(target), "--only-binary=:all:", "--implementation", "cp"]
    cmd += ["--python-version", python_version]
    for p in aarch64_platforms(glibc_minor):
        cmd += ["--platform", p]
    return [*cmd, *requirements]


def qemu_command(
    qemu: Path, rootfs: Path, python_version: str, args: Sequence[str], cpu: str = CPU
) -> list[str]:
    """The rootfs's Python under user-mode qemu (``-L``: its loader and libraries; ``-cpu``:
    the core it emulates)."""
    python = rootfs / "usr" / "bin" / f"python{python_version}"
    return [str(qemu), "-cpu", cpu, "-L", str(rootfs), str(python), *args]


def pytest_args(junit: Path, extra: Sequence[str] = ()) -> list[str]:
    args = ["-m", "pytest", "-p", "no:cacheprovider", "-q", "-rs", f"--junitxml={junit}"]
    for node in DESELECTED:
        args += ["--deselect", node]
    return [*args, *ARM_TESTS, *extra]


def default_onnxruntime(qemu: str, host_version: str | None) -> str:
    """The emulated onnxruntime: the dev venv's under backports' qemu, else the newest that
    bookworm's qemu 7.2 imports (or the dev venv's, if older)."""
    if qemu == "backports":
        if not host_version:
            raise SystemExit("no onnxruntime in this interpreter: pass --onnxruntime VERSION")
        return host_version
    if host_version and version_key(host_version) < version_key(NEWEST_ORT_ON_QEMU72):
        return host_version
    return NEWEST_ORT_ON_QEMU72


def version_key(v: str) -> tuple[int, ...]:
    return tuple(int(p) for p in re.findall(r"\d+", v)[:3])


def argmax(row: Sequence[float]) -> int:
    """The index of the first largest value (numpy's ``argmax``); -1 for an empty row."""
    best = -1
    for i, v in enumerate(row):
        if best < 0 or v > row[best]:
            best = i
    return best


@dataclass(frozen=True)
class Verdict:
    scans: int
    class_differences: int
    max_abs_diff: float
    ok: bool
    why: str = ""


def compare_probabilities(
    a: Sequence[Sequence[float]],
    b: Sequence[Sequence[float]],
    tolerance: float = PROB_TOLERANCE,
) -> Verdict:
    """Same class (the first largest probability) on every scan, and max |Δp| ≤ tolerance."""
    if len(a) != len(b) or any(len(x) != len(y) for x, y in zip(a, b, strict=True)):
        return Verdict(len(a), 0, float("nan"), False, f"shapes differ: {len(a)} vs {len(b)} rows")
    flips = 0
    worst = 0.0
    for x, y in zip(a, b, strict=True):
        if argmax(x) != argmax(y):
            flips += 1
        for p, q in zip(x, y, strict=True):
            d = abs(float(p) - float(q))
            if not d <= worst:  # NaN counts as the worst
                worst = d if d == d else float("inf")
    ok = flips == 0 and worst <= tolerance and len(a) > 0
    why = "" if ok else ("no scans" if not a else f"{flips} class(es) differ, max |Δp| {worst:.3g}")
    return Verdict(len(a), flips, worst, ok, why)


@dataclass
class TestSummary:
    passed: int = 0
    skipped: int = 0
    failed: int = 0
    files: dict[str, int] = field(default_factory=dict)
    skips: list[str] = field(default_factory=list)


def junit_summary(xml_text: str) -> TestSummary:
    """Counts, tests per file and skip reasons of a pytest ``--junitxml`` report."""
    s = TestSummary()
    for case in ET.fromstring(xml_text).iter("testcase"):
        module = case.get("classname", "").split(".")[-1] or "?"
        s.files[module] = s.files.get(module, 0) + 1
        if case.find("failure") is not None or case.find("error") is not None:
            s.failed += 1
        elif (skip := case.find("skipped")) is not None:
            s.skipped += 1
            s.skips.append(f"{module}::{case.get('name')}: {skip.get('message', '')}")
        else:
            s.passed += 1
    return s


# -- building the environment ---------------------------------------------------------------


class Log:
    """Each build step's command and output, appended to ``path``."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.made: list[str] = []  # what this run built (not reused from the cache)
        path.parent.mkdir(parents=True, exist_ok=True)

    def run(self, cmd: Sequence[str], timeout: float, **kw: Any) -> None:
        with self.path.open("a") as f:
            f.write("$ " + " ".join(cmd) + "\n")
            f.flush()
            try:
                code = subprocess.run(
                    cmd, stdout=f, stderr=subprocess.STDOUT, timeout=timeout, **kw
                ).returncode
            except subprocess.TimeoutExpired:
                code = -1
        if code != 0:
            lines = [
                line
                for line in self.path.read_text(errors="replace").splitlines()
                if not line.startswith("WARNING: Location")  # this machine's pip.conf noise
            ]
            tail = "\n".join(lines[-15:])
            raise SystemExit(f"failed ({code}): {' '.join(cmd)}\n{tail}\n(log: {self.path})")

    def capture(self, cmd: Sequence[str], timeout: float) -> str:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        with self.path.open("a") as f:
            f.write("$ " + " ".join(cmd) + "\n" + out.stdout + out.stderr)
        if out.returncode != 0:
            raise SystemExit(f"failed ({out.returncode}): {' '.join(cmd)}\n{out.stderr[-2000:]}")
        return out.stdout


class HostTools:
    """apt-get install of missing host tools, after one ``apt-get update``."""

    def __init__(self, log: Log) -> None:
        self.log = log
        self.updated = False

    def need(self, tools: dict[str, str]) -> None:
        """``tools``: command → Debian package providing it."""
        missing = sorted({pkg for tool, pkg in tools.items() if not shutil.which(tool)})
        if not missing:
            return
        env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
        if not self.updated:
            self.log.run(["apt-get", "update"], TIMEOUT["apt"], env=env)
            self.updated = True
        self.log.run(["apt-get", "install", "-y", *missing], TIMEOUT["apt"], env=env)


def stamped(path: Path, wanted: str) -> bool:
    return path.is_file() and path.read_text() == wanted


def build_rootfs(arm: Path, mirror: str, tools: HostTools, log: Log, force: bool) -> Path:
    """``arm/rootfs``: Debian bookworm arm64 with python3 unpacked (debootstrap's first stage,
    then its base packages with dpkg-deb)."""
    rootfs = arm / "rootfs"
    stamp = arm / "rootfs.stamp"
    debootstrap = ["--foreign", f"--arch={ARCH}", "--include=python3", SUITE]
    wanted = " ".join(["debootstrap", *debootstrap, "ROOTFS", mirror]) + "\n"
    if not force and stamped(stamp, wanted) and (rootfs / "usr" / "bin" / "python3").exists():
        return rootfs
    tools.need({"debootstrap": "debootstrap"})
    stamp.unlink(missing_ok=True)
    shutil.rmtree(rootfs, ignore_errors=True)
    debootstrap_bin = shutil.which("debootstrap") or "/usr/sbin/debootstrap"
    log.run([debootstrap_bin, *debootstrap, str(rootfs), mirror], TIMEOUT["debootstrap"])
    paths = dict(
        line.split(None, 1)
        for line in (rootfs / "debootstrap" / "debpaths").read_text().splitlines()
        if line.strip()
    )
    base = (rootfs / "debootstrap" / "base").read_text().split()
    for pkg in base:
        deb = rootfs / paths[pkg].strip().lstrip("/")
        # tar keeps the merged-/usr symlinks (bin -> usr/bin, lib -> usr/lib) as they are.
        tar = ["tar", "-x", "--keep-directory-symlink", "-C", str(rootfs)]
        with subprocess.Popen(
            ["dpkg-deb", "--fsys-tarfile", str(deb)], stdout=subprocess.PIPE
        ) as p:
            code = subprocess.run(tar, stdin=p.stdout, timeout=TIMEOUT["apt"]).returncode
        if code != 0 or p.returncode != 0:
            raise SystemExit(f"failed to unpack {deb} into {rootfs}")
    for deb in (rootfs / "var" / "cache" / "apt" / "archives").glob("*.deb"):
        deb.unlink()  # unpacked: ~100 MB less in the cache
    if not (rootfs / "usr" / "bin" / "python3").exists():
        raise SystemExit(f"{rootfs}: no usr/bin/python3 after unpacking the base packages")
    stamp.write_text(wanted)
    log.made.append("rootfs")
    return rootfs


def backports_qemu(arm: Path, source: AptSource, log: Log, force: bool) -> Path:
    """``arm/qemu/qemu-aarch64`` from bookworm-backports' qemu-user, through a private apt list."""
    qemu = arm / "qemu" / "qemu-aarch64"
    stamp = arm / "qemu.stamp"
    suite = QEMU_SOURCES["backports"]
    if (
        not force
        and stamp.is_file()
        and stamp.read_text().startswith(source.uri + " ")
        and (qemu.exists())
    ):
        return qemu
    apt = arm / "apt"
    shutil.rmtree(apt, ignore_errors=True)
    for d in ("lists/partial", "cache/archives/partial", "sources.list.d", "download"):
        (apt / d).mkdir(parents=True, exist_ok=True)
    keyring = source.signed_by or DEFAULT_KEYRING
    (apt / "sources.list").write_text(f"deb [signed-by={keyring}] {source.uri} {suite} main\n")
    opts = [
        "-o",
        f"Dir::Etc::SourceList={apt / 'sources.list'}",
        "-o",
        f"Dir::Etc::SourceParts={apt / 'sources.list.d'}",
        "-o",
        f"Dir::State::Lists={apt / 'lists'}",
        "-o",
        f"Dir::Cache={apt / 'cache'}",
        "-o",
        "APT::Sandbox::User=root",
    ]
    log.run(["apt-get", *opts, "update"], TIMEOUT["apt"])
    version = apt_candidate(log.capture(["apt-cache", *opts, "policy", "qemu-user"], 120))
    if not version:
        raise SystemExit(f"no qemu-user in {source.uri} {suite}")
    log.run(
        ["apt-get", *opts, "download", f"qemu-user={version}"], TIMEOUT["apt"], cwd=apt / "download"
    )
    deb = next((apt / "download").glob("qemu-user_*.deb"))
    unpack = apt / "unpack"
    unpack.mkdir()
    with subprocess.Popen(["dpkg-deb", "--fsys-tarfile", str(deb)], stdout=subprocess.PIPE) as p:
        tar = ["tar", "-x", "-C", str(unpack), "./usr/bin/qemu-aarch64"]
        subprocess.run(tar, stdin=p.stdout, check=True, timeout=TIMEOUT["apt"])
    qemu.parent.mkdir(parents=True, exist_ok=True)
    shutil.move(unpack / "usr" / "bin" / "qemu-aarch64", qemu)
    shutil.rmtree(apt / "download")
    shutil.rmtree(unpack)
    stamp.write_text(f"{source.uri} {suite} qemu-user={version}\n")
    log.made.append("qemu")
    return qemu


def system_qemu(tools: HostTools) -> Path:
    tools.need({"qemu-aarch64-static": "qemu-user-static"})
    return Path(shutil.which("qemu-aarch64-static") or "/usr/bin/qemu-aarch64-static")


def guest_environment(site: Path | None, tmp: Path) -> dict[str, str]:
    """This environment for the emulated Python: the wheels and the repository on its path."""
    env = dict(os.environ)
    for k in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "LD_LIBRARY_PATH", "LD_PRELOAD"):
        env.pop(k, None)
    # Tuning for this x86 CPU's OpenBLAS; an aarch64 OpenBLAS picks its own kernel.
    env.pop("OPENBLAS_CORETYPE", None)
    env.pop("OPENBLAS_L2_SIZE", None)
    tmp.mkdir(parents=True, exist_ok=True)
    env["TMPDIR"] = str(tmp)
    env["PYTHONPATH"] = os.pathsep.join([*([str(site)] if site else []), str(REPO)])
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


PROBE = (
    "import json, platform, sys; print(json.dumps({'python': platform.python_version(), "
    "'version': '%d.%d' % sys.version_info[:2], 'machine': platform.machine(), "
    "'libc': platform.libc_ver()[1]}))"
)


@dataclass(frozen=True)
class Guest:
    """The emulated interpreter: qemu, the root, its Python's version, the core, the wheels."""

    qemu: Path
    rootfs: Path
    version: str
    cpu: str = CPU
    site: Path | None = None

    def command(self, args: Sequence[str]) -> list[str]:
        return qemu_command(self.qemu, self.rootfs, self.version, args, self.cpu)

    def env(self, tmp: Path) -> dict[str, str]:
        return guest_environment(self.site, tmp)


def probe(qemu: Path, rootfs: Path, cpu: str, tmp: Path) -> dict[str, str]:
    """The emulated interpreter's versions (its Python and glibc, read from inside)."""
    target = os.readlink(rootfs / "usr" / "bin" / "python3")  # python3.11
    version = target.removeprefix("python")
    out = subprocess.run(
        qemu_command(qemu, rootfs, version, ["-c", PROBE], cpu),
        capture_output=True,
        text=True,
        env=guest_environment(None, tmp),
        timeout=300,
    )
    if out.returncode != 0:
        raise SystemExit(f"the emulated python does not start ({out.returncode}): {out.stderr}")
    info: dict[str, str] = json.loads(out.stdout)
    return info


def check_imports(guest: Guest, tmp: Path) -> dict[str, str]:
    """numpy's and onnxruntime's versions as the emulated Python imports them; a clear exit
    where onnxruntime dies at import (as 1.28+ do under qemu 7.2)."""
    code = (
        "import json, numpy, onnxruntime; print(json.dumps({'numpy': numpy.__version__, "
        "'onnxruntime': onnxruntime.__version__}))"
    )
    out = subprocess.run(
        guest.command(["-c", code]), capture_output=True, text=True, env=guest.env(tmp), timeout=600
    )
    if out.returncode != 0:
        how = f"signal {-out.returncode}" if out.returncode < 0 else f"exit {out.returncode}"
        how = "signal 11 (SIGSEGV)" if out.returncode in (-11, 139) else how
        tail = out.stderr.strip().splitlines()[-1:] or [""]
        raise SystemExit(
            f"FAIL env    numpy + onnxruntime ({guest.site}) die at import under "
            f"{guest.qemu} ({qemu_version(guest.qemu)}): {how}: {tail[0]}\n"
            f"     bookworm's qemu 7.2 runs onnxruntime <= {NEWEST_ORT_ON_QEMU72}: use --qemu "
            f"backports, or --onnxruntime {NEWEST_ORT_ON_QEMU72}"
        )
    versions: dict[str, str] = json.loads(out.stdout.strip().splitlines()[-1])
    return versions


def install_guest_wheels(
    arm: Path, info: dict[str, str], numpy: str, onnxruntime: str, log: Log, force: bool
) -> Path:
    site = arm / "site" / f"py{info['version']}-onnxruntime{onnxruntime}-numpy{numpy}"
    glibc_minor = int(info["libc"].split(".")[1])
    cmd = pip_target_command(
        sys.executable, site, info["version"], glibc_minor, guest_requirements(numpy, onnxruntime)
    )
    stamp = site.with_name(site.name + ".stamp")
    wanted = " ".join(cmd[1:]) + "\n"
    if not force and stamped(stamp, wanted) and site.is_dir():
        return site
    stamp.unlink(missing_ok=True)
    shutil.rmtree(site, ignore_errors=True)
    log.run(cmd, TIMEOUT["pip"])
    stamp.write_text(wanted)
    log.made.append("wheels")
    return site


def x86_onnxruntime(arm: Path, version: str, log: Log) -> Path | None:
    """A ``--target`` folder with onnxruntime ``version`` for x86 (None if it cannot be had)."""
    site = arm / "x86" / f"onnxruntime{version}"
    stamp = site.with_name(site.name + ".stamp")
    if stamped(stamp, version + "\n") and site.is_dir():
        return site
    shutil.rmtree(site, ignore_errors=True)
    cmd = [sys.executable, "-m", "pip", "--disable-pip-version-check", "install", "--quiet"]
    cmd += ["--target", str(site), "--no-deps", "--only-binary=:all:", f"onnxruntime=={version}"]
    try:
        log.run(cmd, TIMEOUT["pip"])
    except SystemExit:
        return None
    stamp.write_text(version + "\n")
    return site


def qemu_version(qemu: Path) -> str:
    out = subprocess.run([str(qemu), "--version"], capture_output=True, text=True, timeout=60)
    m = re.search(r"version (\S+)", out.stdout)
    return m.group(1) if m else "?"


# -- workers: run in the dev venv (x86) or in the emulated Python (arm64) -------------------


def prepare_parity(work: Path) -> None:
    """``_prepare``, in the dev venv: export the models and write the scans and a manifest."""
    import numpy as np

    from aisra.labels import CLASS_NAMES
    from aisra.scan import RANGE_MAX
    from harness.models import train_synthetic_model
    from harness.synthetic import FINE720, LDS01, labeled_scans, room_ranges
    from training.models import model_pipeline
    from training.temporal_export import export_step_artifact

    work.mkdir(parents=True, exist_ok=True)
    half = N_SCANS // 2
    scenes, _ = labeled_scans(half, 360, CLASS_NAMES, seed=11, distractors=0.3, half_view=0.3)
    rooms = room_ranges(FINE720, N_SCANS - half, seed=12)
    np.save(work / "lds01.npy", scenes)
    np.save(work / "fine720.npy", rooms)

    models: list[dict[str, str]] = []
    train_synthetic_model(work / "mlp", seed=0)  # aisra-train's pipeline and export_artifact
    models.append({"name": "mlp", "about": "aisra-train MLP (64), seed 0", "path": "mlp"})

    x, labels = labeled_scans(600, 360, CLASS_NAMES, seed=3, distractors=0.2)
    codes = {c: i for i, c in enumerate(CLASS_NAMES)}
    y = np.array([codes[c] for c in labels.tolist()], dtype=np.int64)
    meta = np.c_[np.zeros(len(x)), 0.1 * np.arange(len(x))]  # one recording, 10 Hz
    pipe = model_pipeline("esn", {"units": 100, "seed": 0}, class_names=list(CLASS_NAMES))
    pipe.fit(np.c_[x.astype(np.float64), meta], y)
    est = pipe["mlp"]
    export_step_artifact(
        "esn",
        est,
        work / "esn",
        classes=[CLASS_NAMES[int(c)] for c in est.classes_],
        beams=360,
        scaler=pipe["scale"].scaler_,
        invalid_value=RANGE_MAX,
    )
    models.append({"name": "esn", "about": "ESN step graph (100 units), seed 0", "path": "esn"})
    fixture = REPO / "tests" / "fixtures" / "sector_model"
    models.append({"name": "sector", "about": "committed fixture", "path": str(fixture)})
    demo = REPO / "demo_out" / "model_round2"
    if (demo / "model.json").is_file():
        models.append({"name": "demo", "about": "demo_out/model_round2", "path": str(demo)})

    def geometry(g: Any) -> list[float]:
        return [g.angle_min, g.angle_increment, g.count, g.range_min, g.range_max]

    manifest = {
        "scans": [
            {"file": "lds01.npy", "geometry": geometry(LDS01)},
            {"file": "fine720.npy", "geometry": geometry(FINE720)},
        ],
        "models": models,
    }
    (work / "manifest.json").write_text(json.dumps(manifest, indent=1))


def run_policies(work: Path, out: Path) -> None:
    """``_policy``, on either side: every model of the manifest over every scan, in order."""
    import platform

    import numpy as np
    import onnxruntime

    from aisra.policy import OnnxPolicy
    from aisra.scan import ScanGeometry

    manifest = json.loads((work / "manifest.json").read_text())
    scans = []
    for s in manifest["scans"]:
        a, inc, count, rmin, rmax = s["geometry"]
        geometry = ScanGeometry(float(a), float(inc), int(count), float(rmin), float(rmax))
        scans += [(row, geometry) for row in np.load(work / s["file"])]
    result: dict[str, Any] = {
        "machine": platform.machine(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "onnxruntime": onnxruntime.__version__,
        "models": {},
    }
    for m in manifest["models"]:
        t0 = time.perf_counter()
        policy = OnnxPolicy(work / m["path"], intra_op_threads=1)
        policy.reset_state()
        probs = []
        for ranges, geometry in scans:
            pre = policy.preprocess(ranges, geometry)
            probs.append(policy.step_proba(pre.ranges).astype(np.float32).tolist())
        result["models"][m["name"]] = {
            "probabilities": probs,
            "stateful": policy.stateful,
            "seconds": time.perf_counter() - t0,
        }
    out.write_text(json.dumps(result))


# -- the checks -------------------------------------------------------------------------------


def check_tests(guest: Guest, work: Path, extra: Sequence[str]) -> bool:
    junit = work / "junit.xml"
    log = work / "pytest.log"
    junit.unlink(missing_ok=True)
    cmd = guest.command(pytest_args(junit, extra))
    t0 = time.monotonic()
    with log.open("w") as f:
        f.write("$ " + " ".join(cmd) + "\n")
        f.flush()
        try:
            code = subprocess.run(
                cmd,
                cwd=REPO,
                env=guest.env(work / "tmp"),
                stdout=f,
                stderr=subprocess.STDOUT,
                timeout=TIMEOUT["tests"],
            ).returncode
        except subprocess.TimeoutExpired:
            code = -1
    seconds = time.monotonic() - t0
    s = junit_summary(junit.read_text()) if junit.is_file() else TestSummary()
    ok = code == 0 and s.failed == 0 and s.passed > 0
    word = "ok  " if ok else "FAIL"
    print(
        f"{word} tests  (arm64, emulated): {s.passed} passed, {s.skipped} skipped, "
        f"{s.failed} failed, {len(DESELECTED)} deselected, in {len(s.files)} files, "
        f"{seconds:.0f} s (pytest exit {code})",
        flush=True,
    )
    print("       ran: " + ", ".join(f"{k} {v}" for k, v in s.files.items()))
    for line in s.skips:
        print(f"       skipped {line}")
    for node, why in DESELECTED.items():
        print(f"       deselected {node.split('/')[-1]}: {why}")
    if not ok:
        tail = log.read_text(errors="replace").splitlines()[-25:]
        print("\n".join("       | " + line for line in tail))
    return ok


def check_parity(guest: Guest, arm: Path, ort: str, log: Log) -> bool:
    work = arm / "work" / "parity"
    shutil.rmtree(work, ignore_errors=True)
    t0 = time.monotonic()
    host_env = dict(os.environ)
    host_env["PYTHONPATH"] = str(REPO)
    log.run([sys.executable, __file__, "_prepare", str(work)], TIMEOUT["policy"], env=host_env)
    prepared = time.monotonic() - t0
    host_ort = host_onnxruntime()
    x86_env = dict(host_env)
    note = ""
    if host_ort != ort:
        x86_site = x86_onnxruntime(arm, ort, log)
        if x86_site is not None:
            x86_env["PYTHONPATH"] = os.pathsep.join([str(x86_site), str(REPO)])
            note = f"; x86's from {x86_site.relative_to(arm)}/ (the dev venv has {host_ort})"
        else:
            note = f"; x86 differs: no x86 onnxruntime {ort}, ran the dev venv's {host_ort}"
    x86_out, arm_out = work / "x86.json", work / "arm64.json"
    log.run(
        [sys.executable, __file__, "_policy", str(work), str(x86_out)],
        TIMEOUT["policy"],
        env=x86_env,
    )
    cmd = guest.command([__file__, "_policy", str(work), str(arm_out)])
    log.run(cmd, TIMEOUT["policy"], env=guest.env(arm / "work" / "tmp"), cwd=REPO)
    a, b = json.loads(x86_out.read_text()), json.loads(arm_out.read_text())
    manifest = json.loads((work / "manifest.json").read_text())
    ok_all = True
    for m in manifest["models"]:
        pa, pb = a["models"][m["name"]], b["models"][m["name"]]
        v = compare_probabilities(pa["probabilities"], pb["probabilities"])
        ok_all &= v.ok
        word = "ok  " if v.ok else "FAIL"
        stateful = ", state carried" if pa["stateful"] else ""
        print(
            f"{word} parity {m['name']:<6} ({m['about']}{stateful}): {v.scans} scans, "
            f"{v.class_differences} class differences, max |Δp| {v.max_abs_diff:.3g} "
            f"(≤ {PROB_TOLERANCE:g}); onnxruntime {a['onnxruntime']} {a['machine']} "
            f"{duration(pa['seconds'])} / {b['onnxruntime']} {b['machine']} "
            f"{duration(pb['seconds'])}{note}",
            flush=True,
        )
    print(
        f"       exported and scans made in {prepared:.0f} s; both sides numpy "
        f"{a['numpy']} / {b['numpy']}, Python {a['python']} / {b['python']}"
    )
    return ok_all


def duration(seconds: float) -> str:
    return f"{seconds * 1000:.0f} ms" if seconds < 1 else f"{seconds:.1f} s"


def host_onnxruntime() -> str | None:
    try:
        return importlib.metadata.version("onnxruntime")
    except importlib.metadata.PackageNotFoundError:
        return None


def host_numpy() -> str:
    try:
        return importlib.metadata.version("numpy")
    except importlib.metadata.PackageNotFoundError:
        raise SystemExit("run this with the dev venv's python (.venv/bin/python)") from None


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["_prepare"]:
        prepare_parity(Path(argv[1]))
        return 0
    if argv[:1] == ["_policy"]:
        run_policies(Path(argv[1]), Path(argv[2]))
        return 0
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument(
        "--qemu",
        choices=sorted(QEMU_SOURCES),
        default="backports",
        help="whose qemu-aarch64: bookworm-backports' (default) or bookworm's",
    )
    parser.add_argument("--onnxruntime", metavar="VERSION", help="the emulated onnxruntime")
    parser.add_argument("--cpu", default=CPU, help=f"the core qemu emulates (default {CPU})")
    parser.add_argument("--mirror", help="a Debian mirror (default: the one apt is set up with)")
    parser.add_argument("--force", action="store_true", help="rebuild the cached environment")
    parser.add_argument("--no-tests", action="store_true", help="skip the emulated tests")
    parser.add_argument("--no-parity", action="store_true", help="skip the parity check")
    parser.add_argument("pytest_args", nargs="*", help="extra pytest arguments (after --)")
    args = parser.parse_args(argv)
    t0 = time.monotonic()
    arm = arm_dir()
    arm.mkdir(parents=True, exist_ok=True)
    log = Log(arm / "build.log")
    log.path.write_text("")  # this run's commands and their output
    tools = HostTools(log)
    source = debian_mirror(system_sources())
    if args.mirror:
        source = AptSource(args.mirror.rstrip("/"), (SUITE,), ("main",), source.signed_by)
    host_ort = host_onnxruntime()
    ort = args.onnxruntime or default_onnxruntime(args.qemu, host_ort)
    numpy = host_numpy()

    rootfs = build_rootfs(arm, source.uri, tools, log, args.force)
    if args.qemu == "backports":
        qemu = backports_qemu(arm, source, log, args.force)
    else:
        qemu = system_qemu(tools)
    info = probe(qemu, rootfs, args.cpu, arm / "work" / "tmp")
    site = install_guest_wheels(arm, info, numpy, ort, log, args.force)
    guest = Guest(qemu, rootfs, info["version"], args.cpu, site)
    imported = check_imports(guest, arm / "work" / "tmp")
    ready = time.monotonic() - t0
    how = f"built {', '.join(log.made)}" if log.made else "cached"
    print(
        f"ok   env    Debian {SUITE} {ARCH} ({source.uri}), Python {info['python']}, "
        f"glibc {info['libc']}, qemu-aarch64 {qemu_version(qemu)} ({QEMU_SOURCES[args.qemu]}) "
        f"-cpu {args.cpu}, numpy {imported['numpy']}, onnxruntime {imported['onnxruntime']} "
        f"(dev venv's: {host_ort}); {how}, ready in "
        f"{ready:.0f} s, under {arm}",
        flush=True,
    )
    ok = True
    if not args.no_tests:
        ok &= check_tests(guest, arm / "work", args.pytest_args)
    if not args.no_parity:
        ok &= check_parity(guest, arm, ort, log)
    print(f"{'ok  ' if ok else 'FAIL'} total  {time.monotonic() - t0:.0f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
