"""Bad input: one line naming the file and the problem, exit 2, nothing under a final name."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from data_tools.bagwrite import BagWriter
from data_tools.cli import main
from tests.data_tools.bags import BAG_NAMES, MS, write_drive_bag


def run_bad(capsys, tmp_path: Path, *args) -> str:
    out = tmp_path / "out"
    rc = main(["bag", *map(str, args), "-o", str(out), "--quiet"])
    _, err = capsys.readouterr()
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("aisra-extract: error: ")
    assert "Traceback" not in err
    assert not out.exists() or list(out.iterdir()) == []
    return lines[0]


def data_file(bag: Path) -> Path:
    """The file holding a bag's messages: the .bag itself or the folder's .db3/.mcap."""
    if bag.is_file():
        return bag
    return next(p for p in bag.iterdir() if p.suffix in (".db3", ".mcap"))


def test_missing_path(tmp_path, capsys):
    line = run_bad(capsys, tmp_path, tmp_path / "nope.bag")
    assert "nope.bag: no such file or directory" in line


def test_random_bytes(tmp_path, capsys):
    junk = tmp_path / "junk.bag"
    junk.write_bytes(np.random.default_rng(1).bytes(5000))
    line = run_bad(capsys, tmp_path, junk)
    assert "junk.bag: random-looking bytes, not a ROS bag" in line
    assert "magic" not in line and "cannot open bag" not in line


def test_random_bytes_without_bag_suffix(tmp_path, capsys):
    junk = tmp_path / "junk.dat"
    junk.write_bytes(np.random.default_rng(2).bytes(5000))
    assert "not a ROS bag" in run_bad(capsys, tmp_path, junk)


def test_empty_folder(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert "empty folder" in run_bad(capsys, tmp_path, tmp_path / "empty")


def test_folder_that_is_not_a_bag(tmp_path, capsys):
    (tmp_path / "notabag").mkdir()
    (tmp_path / "notabag" / "readme.txt").write_text("hello")
    assert "notabag: not a ROS 2 bag folder (no metadata.yaml)" in run_bad(
        capsys, tmp_path, tmp_path / "notabag"
    )


@pytest.mark.parametrize("fmt", ["rosbag1", "sqlite3", "mcap"])
def test_empty_bag(tmp_path, capsys, fmt):
    path = tmp_path / BAG_NAMES[fmt]
    with BagWriter(path, fmt):  # type: ignore[arg-type]
        pass
    line = run_bad(capsys, tmp_path, path)
    assert path.name in line and ("no messages" in line or "no scan topic" in line)


@pytest.mark.parametrize("fraction", [0.02, 0.3, 0.6, 0.9])
def test_truncated_bag_with_no_salvage(tmp_path, capsys, bag_format, fraction):
    """--no-salvage refuses a cut bag, saying what is damaged (salvage: test_salvage.py)."""
    bag = write_drive_bag(tmp_path / BAG_NAMES[bag_format], bag_format, n_scans=200)
    f = data_file(bag.path)
    size = f.stat().st_size
    with f.open("r+b") as fh:
        fh.truncate(int(size * fraction))
    line = run_bad(capsys, tmp_path, bag.path, "--no-salvage")
    assert f"{bag.path}: damaged bag: " in line
    assert "no message could be recovered" in line or "refused because of --no-salvage" in line
    assert "Header could not be read" not in line and "not indexed" not in line


def test_corrupted_messages(tmp_path, capsys, bag_format):
    bag = write_drive_bag(tmp_path / BAG_NAMES[bag_format], bag_format, n_scans=200)
    f = data_file(bag.path)
    data = bytearray(f.read_bytes())
    rng = np.random.default_rng(3)
    start = len(data) // 4
    data[start : start + 20000] = rng.bytes(20000)
    f.write_bytes(bytes(data))
    line = run_bad(capsys, tmp_path, bag.path, "--no-salvage")
    assert bag.path.name in line


def test_no_scan_within_tolerance(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "far.bag", period=2000 * MS, label_offset_ns=900 * MS)
    line = run_bad(capsys, tmp_path, bag.path)
    assert "far.bag: no scan was kept out of 45 read (45 no label within tolerance)" in line


def test_missing_label_topic_lists_the_topics(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "d.bag")
    line = run_bad(capsys, tmp_path, bag.path, "--labels", "odom")
    assert "no label topic '/odom'" in line
    assert (
        "/scan (sensor_msgs/msg/LaserScan, 45)" in line and "/joy (sensor_msgs/msg/Joy, 45)" in line
    )


def test_wrong_topic_type(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "d.bag")
    line = run_bad(capsys, tmp_path, bag.path, "--scan-topic", "/joy")
    assert "scan topic '/joy' has type sensor_msgs/msg/Joy" in line


def test_joystick_with_too_few_axes(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "d.bag")
    line = run_bad(capsys, tmp_path, bag.path, "--joy-linear-axis", "7")
    assert "6 axes; axis 7 was asked for" in line


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--test-size", "1.5"], "--test-size"),
        (["--tolerance", "-1"], "--tolerance"),
        (["--classes", "forward,upward"], "unknown class upward"),
        (["--block-seconds", "0"], "--block-seconds"),
        (["--deadzone", "nan"], "--deadzone"),
        (["--split", "blocks", "--block-seconds", "100"], "time blocks"),
    ],
)
def test_bad_options(tmp_path, capsys, args, needle):
    bag = write_drive_bag(tmp_path / "d.bag")
    assert needle in run_bad(capsys, tmp_path, bag.path, *args)


def test_one_bad_bag_among_good_ones_writes_nothing(tmp_path, capsys):
    good = write_drive_bag(tmp_path / "good.bag")
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"#ROSBAG V2.0\n" + b"\0" * 100)
    assert "junk.bag" in run_bad(capsys, tmp_path, good.path, junk)


# Runs aisra-extract with the table writer wrapped so that, once the whole table is staged, the
# run says so and waits (it would go on to write scaler.json and report.json and commit). SIGINT
# gets Python's own handler back first: a test run started in the background by a shell without
# job control inherits SIGINT ignored, and so would this child.
_PAUSED_RUN = """
import signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)
import data_tools.dataset_format as fmt
real = fmt.write_table
def staged_then_wait(parts, path, ext):
    real(parts, path, ext)
    print("staged", path, flush=True)
    time.sleep(120)
fmt.write_table = staged_then_wait
from data_tools.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("how", ["kill", "interrupt"])
def test_interrupted_run_leaves_no_final_file(tmp_path, how):
    """Stop the process while its output is staged: nothing appears under a final name."""
    bag = write_drive_bag(tmp_path / "big.bag", n_scans=400, classes=["forward", "left"])
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    argv = ["bag", str(bag.path), "-o", str(out), "--quiet"]
    proc = subprocess.Popen(
        [sys.executable, "-c", _PAUSED_RUN, *argv],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()  # blocks until the table is staged
        assert line.startswith("staged "), line + proc.stderr.read()
        staged = Path(line.split(maxsplit=1)[1].strip())
        assert staged.parent == out and staged.name.startswith(".dataset.csv.")
        assert staged.name.endswith(".part") and staged.stat().st_size > 0
        proc.send_signal(signal.SIGKILL if how == "kill" else signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    finals = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert finals == []  # no dataset.csv, scaler.json or report.json
    assert "wrote" not in stdout  # the run never reached its summary
    if how == "kill":
        assert proc.returncode == -signal.SIGKILL
        assert staged.exists()  # killed mid-run: its staged table is still there, hidden
    else:
        assert proc.returncode == 130
        assert stderr.strip() == "aisra-extract: interrupted; nothing written under a final name"
        assert list(out.iterdir()) == []  # the staging was cleaned up too
