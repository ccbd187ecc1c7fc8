"""``scripts/robot_arm.py``'s pure parts: the commands it builds, its apt and pytest parsing and
the parity verdict. No emulator, no network: the emulated run itself is ``make robot-arm``."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _load():
    spec = importlib.util.spec_from_file_location("robot_arm", REPO / "scripts" / "robot_arm.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["robot_arm"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


ra = _load()

# This machine's own layout: deb822 Debian entries beside other vendors' one-line ones.
DEB822 = """\
Types: deb
# http://snapshot.debian.org/archive/debian/20250520T000000Z
URIs: http://deb.debian.org/debian
Suites: bookworm bookworm-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb
URIs: http://deb.debian.org/debian-security
Suites: bookworm-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
"""
NODESOURCE = """\
Types: deb
URIs: https://deb.nodesource.com/node_20.x
Suites: nodistro
Components: main
"""


def test_aarch64_platforms_cover_every_glibc_up_to_the_roots() -> None:
    tags = ra.aarch64_platforms(36)
    assert tags[0] == "manylinux2014_aarch64"
    assert tags[1:] == [f"manylinux_2_{m}_aarch64" for m in range(17, 37)]
    assert ra.aarch64_platforms(17) == ["manylinux2014_aarch64", "manylinux_2_17_aarch64"]


def test_pip_command_asks_for_aarch64_binary_wheels_of_the_roots_python(tmp_path: Path) -> None:
    reqs = ra.guest_requirements("2.4.6", "1.32.0")
    cmd = ra.pip_target_command("/py", tmp_path / "site", "3.11", 36, reqs)
    assert cmd[:3] == ["/py", "-m", "pip"] and "install" in cmd
    assert cmd[cmd.index("--target") + 1] == str(tmp_path / "site")
    assert cmd[cmd.index("--python-version") + 1] == "3.11"
    assert cmd[cmd.index("--implementation") + 1] == "cp"
    assert "--only-binary=:all:" in cmd
    platforms = [cmd[i + 1] for i, a in enumerate(cmd) if a == "--platform"]
    assert platforms == ra.aarch64_platforms(36)
    assert cmd[-4:] == ["numpy==2.4.6", "onnxruntime==1.32.0", "pytest>=8", "pytest-timeout>=2.2"]


def test_qemu_command_runs_the_roots_python_with_its_libraries(tmp_path: Path) -> None:
    root = tmp_path / "rootfs"
    cmd = ra.qemu_command(Path("/q/qemu-aarch64"), root, "3.11", ["-c", "pass"])
    assert cmd == [
        "/q/qemu-aarch64",
        "-cpu",
        "cortex-a76",
        "-L",
        str(root),
        str(root / "usr" / "bin" / "python3.11"),
        "-c",
        "pass",
    ]
    guest = ra.Guest(Path("/q"), root, "3.11", "max", tmp_path / "site")
    assert guest.command(["x"])[1:3] == ["-cpu", "max"]


def test_the_emulated_tests_exist_and_each_deselected_one_is_among_them(tmp_path: Path) -> None:
    args = ra.pytest_args(tmp_path / "j.xml", ["-k", "scan"])
    assert args[:4] == ["-m", "pytest", "-p", "no:cacheprovider"]
    assert f"--junitxml={tmp_path / 'j.xml'}" in args and args[-2:] == ["-k", "scan"]
    for f in ra.ARM_TESTS:
        assert (REPO / f).is_file(), f
        assert f in args
    for node in ra.DESELECTED:
        path, name = node.split("::")
        assert path in ra.ARM_TESTS
        assert re.search(rf"^def {name}\(", (REPO / path).read_text(), re.MULTILINE), node
        assert args[args.index(node) - 1] == "--deselect"


def test_parity_verdicts_on_known_pairs() -> None:
    a = [[0.7, 0.2, 0.1], [0.1, 0.1, 0.8]]
    assert ra.compare_probabilities(a, a) == ra.Verdict(2, 0, 0.0, True)
    near = [[0.7 + 1e-7, 0.2 - 1e-7, 0.1], [0.1, 0.1, 0.8 - 5e-7]]
    v = ra.compare_probabilities(a, near)
    assert v.ok and v.class_differences == 0 and v.max_abs_diff == pytest.approx(5e-7)
    far = [[0.7, 0.2, 0.1], [0.1, 0.1 + 2e-6, 0.8 - 2e-6]]
    v = ra.compare_probabilities(a, far)
    assert not v.ok and v.class_differences == 0 and v.max_abs_diff == pytest.approx(2e-6)
    assert "2e-06" in v.why
    # A near tie decided the other way: a class difference, however small the gap.
    flip = ra.compare_probabilities([[0.5000001, 0.4999999]], [[0.4999999, 0.5000001]])
    assert not flip.ok and flip.class_differences == 1 and flip.max_abs_diff < 1e-6
    assert not ra.compare_probabilities(a, a[:1]).ok  # a scan missing on one side
    assert not ra.compare_probabilities([[0.5, float("nan")]], [[0.5, 0.5]]).ok
    assert not ra.compare_probabilities([], []).ok  # no scans compared is no pass
    assert ra.compare_probabilities(a, far, tolerance=1e-5).ok


def test_argmax_takes_the_first_of_equal_maxima_as_numpy_does() -> None:
    assert ra.argmax([0.2, 0.4, 0.4]) == 1
    assert ra.argmax([0.9]) == 0
    assert ra.argmax([]) == -1


def test_the_debian_mirror_is_the_one_apt_uses() -> None:
    sources = ra.parse_sources(DEB822, deb822=True) + ra.parse_sources(NODESOURCE, deb822=True)
    sources += ra.parse_sources(
        "deb https://packages.cloud.google.com/apt cloud-sdk-bookworm main\n", deb822=False
    )
    m = ra.debian_mirror(sources)
    assert m.uri == "http://deb.debian.org/debian"
    assert m.signed_by == "/usr/share/keyrings/debian-archive-keyring.gpg"
    one_line = ra.parse_sources(
        "# a comment\ndeb [arch=amd64 signed-by=/k.gpg] http://ftp.de.debian.org/debian/ "
        "bookworm main contrib\ndeb-src http://x/debian bookworm main\n",
        deb822=False,
    )
    assert one_line == [
        ra.AptSource(
            "http://ftp.de.debian.org/debian", ("bookworm",), ("main", "contrib"), "/k.gpg"
        )
    ]
    with pytest.raises(SystemExit, match="no apt source of Debian bookworm"):
        ra.debian_mirror(ra.parse_sources(NODESOURCE, deb822=True))


def test_apt_candidate_is_read_from_apt_cache_policy() -> None:
    out = (
        "qemu-user:\n  Installed: (none)\n  Candidate: 1:10.0.2+ds-2+deb13u1~bpo12+1\n"
        "  Version table:\n     1:10.0.2+ds-2+deb13u1~bpo12+1 100\n"
    )
    assert ra.apt_candidate(out) == "1:10.0.2+ds-2+deb13u1~bpo12+1"
    assert ra.apt_candidate("x:\n  Installed: (none)\n  Candidate: (none)\n") is None
    assert ra.apt_candidate("") is None


def test_default_onnxruntime_follows_the_emulator() -> None:
    assert ra.default_onnxruntime("backports", "1.32.0") == "1.32.0"
    assert ra.default_onnxruntime("bookworm", "1.32.0") == ra.NEWEST_ORT_ON_QEMU72 == "1.27.0"
    assert ra.default_onnxruntime("bookworm", "1.20.1") == "1.20.1"
    with pytest.raises(SystemExit, match="--onnxruntime"):
        ra.default_onnxruntime("backports", None)


def test_junit_summary_counts_and_gives_skip_reasons() -> None:
    xml = """<?xml version="1.0"?><testsuites><testsuite>
    <testcase classname="tests.aisra.test_scan" name="test_a"/>
    <testcase classname="tests.aisra.test_scan" name="test_b"><failure message="x"/></testcase>
    <testcase classname="tests.aisra.test_policy" name="test_c">
      <skipped message="could not import 'onnx'"/></testcase>
    <testcase classname="tests.aisra.test_policy" name="test_d"><error message="y"/></testcase>
    </testsuite></testsuites>"""
    s = ra.junit_summary(xml)
    assert (s.passed, s.skipped, s.failed) == (1, 1, 2)
    assert s.files == {"test_scan": 2, "test_policy": 2}
    assert s.skips == ["test_policy::test_c: could not import 'onnx'"]


def test_guest_environment_holds_the_wheels_and_the_repository_only(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PYTHONPATH", "/desktop/site-packages")
    monkeypatch.setenv("VIRTUAL_ENV", "/venv")
    monkeypatch.setenv("LD_LIBRARY_PATH", "/x86/lib")
    monkeypatch.setenv("OPENBLAS_CORETYPE", "Haswell")
    env = ra.guest_environment(tmp_path / "site", tmp_path / "tmp")
    assert env["PYTHONPATH"].split(":") == [str(tmp_path / "site"), str(REPO)]
    assert env["TMPDIR"] == str(tmp_path / "tmp") and (tmp_path / "tmp").is_dir()
    for k in ("VIRTUAL_ENV", "LD_LIBRARY_PATH", "OPENBLAS_CORETYPE"):
        assert k not in env


def test_the_cache_lives_under_the_robot_root(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("AISRA_ROBOT_ROOT", raising=False)
    assert ra.arm_dir() == REPO / ".venv-robot" / "arm64"
    monkeypatch.setenv("AISRA_ROBOT_ROOT", str(tmp_path))
    assert ra.arm_dir() == tmp_path / "arm64"
