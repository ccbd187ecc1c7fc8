"""The README's quick start, run as a user types it, the way doctest runs examples.

The README marks its quick-start command blocks with ``<!-- quickstart: NAME -->`` before a
``sh`` block, and the output it shows with ``<!-- quickstart-output: NAME -->``. Here a tiny
bag is written with rosbags where the ``record`` block's ``ros2 bag record -o`` would put it
(an mcap folder with the topics that line records), then the ``inspect``, ``extract`` and
``train`` lines run in a shell, unchanged but for :data:`SMALL` appended (a few epochs), and
the ``node`` line starts the installed ``aisra-node`` on the model they made, which answers one
scan over DDS. The output blocks must match what the commands print, numbers and class names
aside (they depend on the data).
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aisra.labels import CLASS_NAMES, DEFAULT_VELOCITIES

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
BIN = Path(sys.executable).parent
BLOCK = re.compile(r"<!-- quickstart: (\w+) -->\n```sh\n(.*?)```", re.S)
OUTPUT = re.compile(r"<!-- quickstart-output: (\w+) -->\n```\n(.*?)```", re.S)
# Options appended to a block's command lines to keep the run small.
SMALL = {"train": "--epochs 3 --quiet"}
CLASSES = ("forward", "left", "right")
T0 = 1_700_000_000_000_000_000
SCAN_PERIOD_NS = 200_000_000
LASER_X = -0.032  # a TurtleBot3 Burger's LDS-01 sits 32 mm behind base_link


def blocks() -> dict[str, list[str]]:
    """The README's quick-start blocks: name → command lines (continuations joined)."""
    found = {}
    for name, body in BLOCK.findall(README.read_text(encoding="utf-8")):
        found[name] = [line for line in body.replace("\\\n", " ").splitlines() if line.strip()]
    return found


def outputs() -> dict[str, list[str]]:
    text = README.read_text(encoding="utf-8")
    return {name: body.strip("\n").splitlines() for name, body in OUTPUT.findall(text)}


def _line_pattern(line: str) -> re.Pattern[str]:
    """A line of shown output as a pattern: numbers and class names stand for any."""
    parts = []
    for token in re.split(r"(\s+)", line.strip()):
        if not token:
            continue
        if token.isspace():
            parts.append(r"\s+")
        elif token.rstrip(",") in CLASS_NAMES:
            parts.append(r"\w+" + ("," if token.endswith(",") else ""))
        else:
            for i, piece in enumerate(re.split(r"(\d+(?:[.,]\d+)*)", token)):
                parts.append(r"\d+(?:[.,]\d+)*" if i % 2 else re.escape(piece))
    return re.compile("".join(parts))


def assert_shown_output(name: str, printed: str) -> None:
    """Each line the README shows for ``name`` matches a line printed, in the same order."""
    lines = printed.splitlines()
    at = 0
    for shown in outputs()[name]:
        pattern = _line_pattern(shown)
        for k in range(at, len(lines)):
            if pattern.fullmatch(lines[k].strip()):
                at = k + 1
                break
        else:
            raise AssertionError(f"README {name!r} output line not printed:\n{shown}\n{printed}")


def run_block(name: str, cwd: Path) -> str:
    """Run a quick-start block's lines in bash in ``cwd``; their stdout."""
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}")
    printed = []
    for line in blocks()[name]:
        command = f"{line} {SMALL[name]}" if name in SMALL else line
        out = subprocess.run(
            ["bash", "-c", command], cwd=cwd, env=env, capture_output=True, text=True, timeout=240
        )
        assert out.returncode == 0, f"README {name!r}: {command}\n{out.stdout}\n{out.stderr}"
        printed.append(out.stdout)
    return "\n".join(printed)


def recorded_bag(cwd: Path) -> tuple[Path, list[str]]:
    """Where the README's ``ros2 bag record`` line writes its bag, and the topics it records."""
    (line,) = blocks()["record"]
    words = shlex.split(line)
    assert words[:3] == ["ros2", "bag", "record"], line
    out = words[words.index("-o") + 1]
    topics = [w for w in words[3:] if w.startswith("/")]
    return cwd / out, topics


def write_tiny_bag(path: Path) -> None:
    """60 s of driving as ``ros2 bag record`` keeps it (mcap): a 5 Hz LDS-01 ``/scan`` whose
    obstacle's bearing says the class, ``/cmd_vel`` at 10 Hz (a teleop with autorepeat), ``/odom``
    and the laser's mounting on ``/tf_static``; the class changes every 3 s."""
    from data_tools.bagwrite import BagWriter
    from harness.synthetic import LDS01, class_ranges

    rng = np.random.default_rng(0)
    path.parent.mkdir(parents=True, exist_ok=True)
    with BagWriter(path, "mcap") as w:
        w.write_tf(
            "/tf_static", T0, [("base_link", "base_scan", (LASER_X, 0, 0.172), (0, 0, 0, 1))]
        )
        for k in range(300):
            t = T0 + k * SCAN_PERIOD_NS
            name = CLASSES[(k // 15) % len(CLASSES)]
            lin, ang = DEFAULT_VELOCITIES[name]
            w.write_scan(
                "/scan",
                t,
                class_ranges(name, LDS01, rng),
                angle_min=LDS01.angle_min,
                angle_increment=LDS01.angle_increment,
                range_min=LDS01.range_min,
                range_max=LDS01.range_max,
            )
            w.write_odom("/odom", t + 10_000_000, x=0.0, y=0.0, yaw=0.0, linear=lin, angular=ang)
            for j in range(2):
                w.write_twist("/cmd_vel", t + 30_000_000 + j * SCAN_PERIOD_NS // 2, lin, ang)
        # the bringup's odometry frame, as a robot's /tf carries it
        w.write_tf("/tf", T0, [("odom", "base_link", (0, 0, 0), (0, 0, 0, 1))])


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A directory holding the bag the README's record line would have written."""
    pytest.importorskip("rosbags")
    cwd = tmp_path_factory.mktemp("quickstart")
    bag, _ = recorded_bag(cwd)
    write_tiny_bag(bag)
    return cwd


@pytest.fixture(scope="module")
def extracted(workdir: Path) -> str:
    return run_block("extract", workdir)


@pytest.fixture(scope="module")
def trained(workdir: Path, extracted: str) -> str:
    pytest.importorskip("torch")
    return run_block("train", workdir)


def test_the_readme_has_the_quick_start_blocks() -> None:
    assert list(blocks()) == ["record", "inspect", "extract", "train", "node"]
    assert set(outputs()) == {"inspect", "train"}
    assert len(README.read_text(encoding="utf-8").splitlines()) <= 200


def test_the_record_line_records_what_the_pipeline_reads(tmp_path: Path) -> None:
    """The laser, the command, odometry and both TF topics, as the test's bag holds them."""
    bag, topics = recorded_bag(tmp_path)
    assert topics == ["/scan", "/cmd_vel", "/odom", "/tf", "/tf_static"]
    pytest.importorskip("rosbags")
    from rosbags.highlevel import AnyReader

    write_tiny_bag(bag)
    with AnyReader([bag]) as reader:
        assert sorted(c.topic for c in reader.connections) == sorted(topics)


def test_inspect_prints_what_the_readme_shows(workdir: Path) -> None:
    printed = run_block("inspect", workdir)
    assert_shown_output("inspect", printed)
    assert f"x {LASER_X} m" in printed  # the mounting from /tf_static


def test_extract_writes_a_dataset_of_every_scan(workdir: Path, extracted: str) -> None:
    report = json.loads((workdir / "data" / "report.json").read_text())
    assert report["scans"]["read"] == report["scans"]["kept"] == 300
    assert report["split"]["kind"] == "blocks"
    with (workdir / "data" / "dataset.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 300
    assert {row["label"] for row in rows} == set(CLASSES)
    assert {row["split"] for row in rows} == {"train", "test"}
    assert "hint:" not in extracted  # the README's --match is the right one for this bag


def test_train_prints_the_report_the_readme_reads(workdir: Path, trained: str) -> None:
    assert_shown_output("train", trained)
    meta = json.loads((workdir / "model" / "model.json").read_text())
    assert meta["classes"] == list(CLASSES)
    assert (workdir / "model" / "model.onnx").is_file()


@pytest.mark.ros
def test_the_node_line_answers_a_scan_with_the_trained_model(
    workdir: Path, trained: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The README's ``aisra-node`` line, run from where the model was trained: it answers a
    scan of a left-turn scene with the model's velocity for ``left``."""
    pytest.importorskip("rclpy")
    from harness.client import ScanClient
    from harness.process import NodeProcess
    from harness.synthetic import LDS01, class_ranges

    (line,) = blocks()["node"]
    words = shlex.split(line)
    assert words[:2] == ["aisra-node", "--ros-args"], line
    meta = json.loads((workdir / "model" / "model.json").read_text())
    monkeypatch.chdir(workdir)  # the node resolves the line's relative model_dir here
    with (
        NodeProcess(command=[str(BIN / words[0])], ros_args=words[2:]) as node,
        ScanClient() as client,
    ):
        assert "classes forward,left,right" in node.wait_ready()
        client.wait_connected()
        scan = class_ranges("left", LDS01, np.random.default_rng(7))
        reply = client.request(scan, LDS01, frame_id="base_scan")
    assert reply.prediction is not None and reply.prediction.class_name == "left"
    linear, angular = meta["velocities"]["left"]
    assert math.isclose(reply.command.linear, linear, abs_tol=1e-6)
    assert math.isclose(reply.command.angular, angular, abs_tol=1e-6)
