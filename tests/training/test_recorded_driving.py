"""What the bag records reaches ``model.json``: each class's velocity as the person drove it
(the median twist of its train rows) and the laser the model was trained on, which the policy
then maps another laser onto."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aisra.artifact import TrainingLaser, read_meta
from aisra.labels import DEFAULT_VELOCITIES
from aisra.policy import OnnxPolicy
from aisra.scan import ScanGeometry, preprocess_scan
from data_tools.recorded import class_velocities
from training.cli import main as train_main

extract_cli = pytest.importorskip("data_tools.cli")
pytest.importorskip("data_tools.bagwrite")
from tests.data_tools.bags import write_scan_bag  # noqa: E402

T0 = 1_700_000_000_000_000_000
PERIOD = 200_000_000  # 5 Hz
RANGE_MAX = 3.5
GEOMETRY = ScanGeometry(
    angle_min=0.0, angle_increment=math.pi / 180, count=360, range_min=0.12, range_max=RANGE_MAX
)
# How this person drove: slower ahead and sharper turns than the defaults, with some wobble.
DRIVEN = {"forward": (0.18, 0.0), "left": (0.0, 1.7), "right": (0.0, -1.7)}


def _twist(label: str, k: int) -> tuple[float, float]:
    lin, ang = DRIVEN[label]
    wobble = 0.01 * ((k * 7) % 5 - 2)  # -0.02 … +0.02, the same for train and test
    return (lin + wobble if lin else 0.0, ang + wobble if ang else 0.0)


@pytest.fixture(scope="module")
def driven_dataset(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[Path, np.ndarray, list[str]]:
    """A /cmd_vel bag of learnable scans, extracted: the folder, the scans, their labels."""
    from harness.synthetic import labeled_scans

    tmp = tmp_path_factory.mktemp("driven")
    ranges, labels = labeled_scans(300, 360, tuple(DRIVEN), 5)
    ranges = np.minimum(ranges, RANGE_MAX).astype(np.float32)
    bag = tmp / "drive.bag"
    write_scan_bag(
        bag,
        ranges,
        GEOMETRY,
        lambda w, k, t: w.write_twist("/cmd_vel", t + 30_000_000, *_twist(str(labels[k]), k)),
        t0=T0,
        period=PERIOD,
    )
    data = tmp / "data"
    assert extract_cli.main(["bag", str(bag), "-o", str(data), "--labels", "cmd_vel"]) == 0
    return data, ranges, [str(x) for x in labels]


def test_the_dataset_records_each_class_median_twist_over_its_train_rows(
    driven_dataset: tuple[Path, np.ndarray, list[str]],
) -> None:
    data, _, _ = driven_dataset
    report = json.loads((data / "report.json").read_text())
    rows = pd.read_csv(data / "dataset.csv", usecols=["stamp_ns", "label", "split"])
    k = ((rows["stamp_ns"] - T0) // PERIOD).to_numpy()
    train = rows["split"].to_numpy() == "train"
    recorded = report["velocities"]["classes"]
    assert set(recorded) == set(DRIVEN)
    for name in DRIVEN:
        mine = [_twist(name, int(i)) for i in k[train & (rows["label"].to_numpy() == name)]]
        lin, ang = np.median(np.asarray(mine), axis=0)
        assert recorded[name]["linear"] == pytest.approx(lin, abs=1e-4)
        assert recorded[name]["angular"] == pytest.approx(ang, abs=1e-4)
        assert recorded[name]["rows"] == len(mine)
    assert "/cmd_vel" in report["velocities"]["source"]
    assert report["velocities"]["classes"]["left"]["angular"] == pytest.approx(1.7, abs=0.02)


def test_test_rows_do_not_move_the_medians() -> None:
    labels = np.array(["forward"] * 4 + ["left"] * 2)
    twist = np.array([[0.1, 0], [0.2, 0], [0.3, 0], [9.0, 0], [0, 1.0], [0, np.nan]])
    train = np.array([True, True, True, False, True, True])
    v = class_velocities(labels, twist, train)
    assert v == {
        "forward": {"linear": 0.2, "angular": 0.0, "rows": 3},
        "left": {"linear": 0.0, "angular": 1.0, "rows": 1},  # the NaN twist is left out
    }


def test_the_model_drives_the_classes_as_recorded_and_knows_its_laser(
    driven_dataset: tuple[Path, np.ndarray, list[str]],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    data, ranges, _ = driven_dataset
    recorded = json.loads((data / "report.json").read_text())["velocities"]["classes"]
    model = tmp_path / "model"
    capsys.readouterr()
    argv = [str(data), "-o", str(model), "--hidden", "32", "--epochs", "20", "--quiet"]
    assert train_main(argv) == 0
    out = capsys.readouterr().out
    meta = read_meta(model)
    for name in DRIVEN:
        assert meta.velocities[name] == [recorded[name]["linear"], recorded[name]["angular"]]
        assert meta.velocities[name] != list(DEFAULT_VELOCITIES[name])
    assert "median of the train rows' recorded commands" in out
    report = json.loads((model / "report.json").read_text())
    assert {v["from"] for v in report["velocities"].values()} == {"recorded"}
    assert meta.laser is not None
    laser = TrainingLaser.from_meta(meta.laser)
    assert (laser.beams, laser.field_of_view_deg, laser.range_max) == (360, 360.0, RANGE_MAX)
    assert laser.range_min == pytest.approx(0.12)  # a float32 in the message

    # A 12 m laser on the same robot: the model sees what its 3.5 m laser would have seen.
    policy = OnnxPolicy(model)
    far = replace_range_max(GEOMETRY, 12.0)
    scan = ranges[0].copy()
    scan[200:230] = 8.0  # a wall the 3.5 m laser could not see
    scan[10] = np.nan  # and one invalid return
    seen = policy.preprocess(scan, far)
    short = scan.copy()
    short[200:230] = np.inf  # the training laser: no return there
    expected = preprocess_scan(short, GEOMETRY, beams=360, invalid_value=meta.invalid_value)
    np.testing.assert_array_equal(seen.ranges, expected.ranges)
    assert float(seen.ranges[215]) == RANGE_MAX
    # the returns beyond the training reach are valid for this laser: only the NaN is invalid
    assert int(seen.invalid) == 1


def replace_range_max(g: ScanGeometry, range_max: float) -> ScanGeometry:
    return ScanGeometry(g.angle_min, g.angle_increment, g.count, g.range_min, range_max)


def test_joystick_labels_keep_the_default_velocities(tmp_path: Path) -> None:
    from tests.data_tools.bags import write_drive_bag

    bag = write_drive_bag(tmp_path / "joy.bag", label="joy")
    data = tmp_path / "data"
    assert extract_cli.main(["bag", str(bag.path), "-o", str(data), "--quiet"]) == 0
    assert "velocities" not in json.loads((data / "report.json").read_text())


def test_mismatches_say_what_differs() -> None:
    laser = TrainingLaser(360, 360.0, 0.12, 5.0)
    assert laser.mismatches(replace_range_max(GEOMETRY, 5.1)) == []  # within 5 %
    far = laser.mismatches(replace_range_max(GEOMETRY, 12.0))
    assert len(far) == 1 and "read as no-return" in far[0] and "12 m" in far[0]
    short = laser.mismatches(replace_range_max(GEOMETRY, 3.5))
    assert len(short) == 1 and "retrain" in short[0]
    half = ScanGeometry(-math.pi / 2, math.pi / 360, 360, 0.12, 5.0)  # 180° in 360 beams
    (fov,) = laser.mismatches(half)
    assert "field of view 180°" in fov and "no-return" in fov
    coarse = ScanGeometry(0.0, math.pi / 90, 180, 0.12, 5.0)
    (beams,) = laser.mismatches(coarse)
    assert beams.startswith("180 beams")
    assert laser.onto(replace_range_max(GEOMETRY, 3.5)).range_max == 3.5  # never stretched
