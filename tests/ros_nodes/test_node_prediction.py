"""The ~/prediction message, written and read back (message classes only, no DDS)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time

from aisra.control import STOP_ZONE, UNUSABLE_SCAN, Decision
from ros_nodes.prediction import prediction_msg, read_prediction

CLASSES = ["forward", "left", "right"]


def test_prediction_round_trip() -> None:
    probs = np.array([0.7, 0.2, 0.1], dtype=np.float32)
    d = Decision(0.0, 0.3, 0, "forward", probs, STOP_ZONE, 0.15)
    msg = prediction_msg(d, Time(sec=12, nanosec=345), CLASSES, "ab" * 32)
    assert msg.status[0].message == "forward"
    assert msg.status[0].hardware_id == "ab" * 32
    p = read_prediction(msg)
    assert p.stamp_ns == 12_000_000_345
    assert (p.class_index, p.class_name, p.reason) == (0, "forward", STOP_ZONE)
    assert (p.linear, p.angular) == (0.0, 0.3)
    assert p.probabilities == pytest.approx(dict(zip(CLASSES, [0.7, 0.2, 0.1], strict=True)))
    assert p.confidence == pytest.approx(0.7)


def test_prediction_without_a_class() -> None:
    d = Decision(0.0, 0.0, -1, "", np.zeros(0, np.float32), UNUSABLE_SCAN, float("inf"))
    p = read_prediction(prediction_msg(d, Time(), CLASSES, ""))
    assert (p.class_index, p.class_name, p.reason, p.probabilities) == (-1, "", UNUSABLE_SCAN, {})
