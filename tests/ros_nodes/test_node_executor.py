"""The ``executor`` parameter's refusal where rclpy has no events executor (Humble's rclpy 3.3).

The node's DDS tests run on either executor (``AISRA_NODE_EXECUTOR=events``, see
tests/robot/test_robot_install.py); this is the one path no installable rclpy takes.
"""

from __future__ import annotations

import sys

import pytest

from aisra.errors import AisraError

pytestmark = pytest.mark.ros
pytest.importorskip("rclpy")


def test_events_on_an_rclpy_without_it_is_one_start_up_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from ros_nodes import aisra_node

    # As on Humble: `from rclpy.experimental import EventsExecutor` raises ImportError.
    monkeypatch.setitem(sys.modules, "rclpy.experimental", None)
    with pytest.raises(AisraError) as e:
        aisra_node.make_executor("events")
    text = str(e.value)
    assert "\n" not in text
    assert text.startswith("parameter executor 'events' needs rclpy.experimental.EventsExecutor")
    assert "use executor 'single'" in text
