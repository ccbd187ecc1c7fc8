"""ros_nodes.frames: the mounting per scan frame, with a stand-in for TF (no rclpy needed).

tf2_ros is not on PyPI, so the TF path runs here against a fake lookup; ``tf_lookup`` itself
is checked to give None where tf2_ros cannot be imported.
"""

from __future__ import annotations

import importlib.util
import math

import pytest

from aisra.mounting import IDENTITY, Mounting, MountingError
from ros_nodes.frames import FrameResolver, model_reprojected, recorded_mountings, tf_lookup

TB4 = Mounting(yaw=math.pi / 2, x=0.004)


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def resolver(tf: dict[str, Mounting] | None, params: Mounting = IDENTITY, **kw):
    logs: list[tuple[str, str]] = []

    def lookup(base: str, frame: str) -> Mounting | None:
        assert base == "base_link"
        m = (tf or {}).get(frame)
        if m == "tilted":
            raise MountingError("the laser is tilted 30.0° from level")
        return m

    clock = Clock()
    r = FrameResolver(
        "base_link",
        params,
        lookup=lookup if tf is not None else None,
        model_reprojected=kw.get("reprojected", False),
        log=lambda level, text: logs.append((level, text)),
        clock=clock,
        recorded=kw.get("recorded"),
        explicit=kw.get("explicit", True),
    )
    return r, logs, clock


def test_without_tf_the_parameters_are_the_first_frames():
    r, logs, _ = resolver(None, Mounting(yaw=1.0, x=0.1))
    fm = r.resolve("laser")
    assert fm is not None and fm.mounting == Mounting(yaw=1.0, x=0.1)
    assert (fm.source, fm.offset) == ("parameters", True)
    assert logs == [
        (
            "info",
            "scan frame 'laser' in base_link: yaw 57.3°, x 0.1 m, y 0 m "
            "(from parameters, offset applied)",
        )
    ]
    assert r.resolve("laser") is fm  # cached
    assert r.resolve("other") is None and "changed to 'other'" in r.last_error
    assert not r.waiting_for_tf


def test_tf_gives_the_mounting_and_a_new_frame_it_knows():
    r, _, _ = resolver({"rplidar_link": TB4, "rear": Mounting(yaw=math.pi)})
    fm = r.resolve("rplidar_link")
    assert fm is not None and (fm.mounting, fm.source) == (TB4, "tf")
    assert fm.offset is False  # the model was not trained reprojected: rotation only
    assert r.resolve("rear").mounting.yaw == math.pi
    assert r.resolve("nowhere") is None


def test_tf_offset_applies_only_for_a_reprojected_model():
    r, _, _ = resolver({"rplidar_link": TB4}, reprojected=True)
    assert r.resolve("rplidar_link").offset is True
    assert model_reprojected({"frame": {"reprojected": True}}) is True
    assert model_reprojected({}) is False and model_reprojected({"frame": None}) is False


def test_the_first_frame_waits_for_tf_then_falls_back_to_the_parameters():
    r, logs, clock = resolver({}, Mounting(yaw=0.5))
    assert r.resolve("laser") is None and r.waiting_for_tf
    clock.t += 2.0
    assert r.resolve("laser") is None
    clock.t += 1.5
    fm = r.resolve("laser")
    assert fm is not None and fm.source == "parameters" and fm.mounting.yaw == 0.5
    assert any(level == "warning" and "after 3 s" in text for level, text in logs)
    assert not r.waiting_for_tf


def test_a_tilted_laser_in_tf_is_not_used():
    r, _, clock = resolver({"laser": "tilted"})  # type: ignore[dict-item]
    assert r.resolve("laser") is None
    assert "tilted" in r.last_error and not r.waiting_for_tf
    clock.t += 10.0  # no fallback to the parameters for a mounting TF says cannot be used
    assert r.resolve("laser") is None


def test_tf_lookup_is_none_without_tf2_ros():
    if importlib.util.find_spec("tf2_ros") is not None:
        pytest.skip("tf2_ros is installed here")
    assert tf_lookup(object()) is None


# model.json's training.frame as the extractor writes it: the TurtleBot 4's laser from the bags'
# TF, and a frame whose mounting the extractor only assumed (not to be trusted).
TRAINING = {
    "frame": {
        "reprojected": False,
        "mountings": [
            {"frame_id": "rplidar_link", "mounting": TB4.to_dict(), "source": "tf_static"},
            {"frame_id": "base_scan", "mounting": IDENTITY.to_dict(), "source": "none"},
        ],
    }
}


def test_the_mountings_model_json_recorded_from_tf_are_trusted():
    assert recorded_mountings(TRAINING) == {"rplidar_link": TB4}
    assert recorded_mountings({}) == {} and recorded_mountings({"frame": None}) == {}
    twice = {"frame": {"mountings": [*TRAINING["frame"]["mountings"]] * 2}}
    assert recorded_mountings(twice) == {"rplidar_link": TB4}
    clash = {"frame": {"mountings": [
        {"frame_id": "laser", "mounting": TB4.to_dict(), "source": "tf"},
        {"frame_id": "laser", "mounting": IDENTITY.to_dict(), "source": "tf"},
    ]}}  # fmt: skip
    assert recorded_mountings(clash) == {}  # ambiguous: neither


def test_without_tf_or_parameters_model_json_gives_the_mounting():
    r, logs, _ = resolver(None, recorded=recorded_mountings(TRAINING), explicit=False)
    fm = r.resolve("rplidar_link")
    assert fm is not None and (fm.mounting, fm.source, fm.offset) == (TB4, "model.json", False)
    assert logs[-1] == ("info", fm.describe("base_link"))
    assert "from model.json" in logs[-1][1]
    assert r.resolve("/rplidar_link") is not None  # a ROS 1 style frame_id is the same frame


def test_a_frame_the_model_never_saw_does_not_drive():
    r, _, _ = resolver(None, recorded=recorded_mountings(TRAINING), explicit=False)
    assert r.resolve("laser_frame") is None
    assert "'laser_frame' is not one the model was trained on ('rplidar_link')" in r.last_error
    assert "Set laser_yaw" in r.last_error and "publish TF" in r.last_error


def test_given_parameters_override_model_json():
    recorded = recorded_mountings(TRAINING)
    r, _, _ = resolver(None, IDENTITY, recorded=recorded, explicit=True)
    fm = r.resolve("rplidar_link")
    assert fm is not None and (fm.mounting, fm.source) == (IDENTITY, "parameters")


def test_a_model_that_recorded_nothing_keeps_the_parameters_defaults():
    r, _, _ = resolver(None, recorded={}, explicit=False)
    fm = r.resolve("laser")
    assert fm is not None and (fm.mounting, fm.source) == (IDENTITY, "parameters")


def test_tf_wins_and_a_disagreement_with_model_json_is_a_warning():
    recorded = recorded_mountings(TRAINING)
    r, logs, _ = resolver({"rplidar_link": Mounting(yaw=-math.pi / 2)}, recorded=recorded)
    fm = r.resolve("rplidar_link")
    assert fm is not None and fm.source == "tf" and fm.mounting.yaw == -math.pi / 2
    assert "differs from the mounting the model was trained on" in r.warning
    assert ("warning", r.warning) in logs
    close = Mounting(yaw=math.pi / 2 + math.radians(3), x=0.02)  # within 5° and 0.05 m
    r, _, _ = resolver({"rplidar_link": close}, recorded=recorded)
    assert r.resolve("rplidar_link") is not None and r.warning == ""
