"""The node's ride-through of a laser dropout: the ROS side of :class:`aisra.forward.RideThrough`.

Off (``forward_model_dir`` empty, the default): nothing here runs and the node behaves as
before. On: after every real scan the forward model predicts the next scan; when no scan has
come for one scan period (the forward model's ``period``), a timer ticking every tenth of a
period feeds the predicted scan to the controller, whose pipeline scales the policy's command by
``ride_through_speed_scale`` before the safety monitor acts on it (on the predicted ranges), and
publishes it, for at most ``ride_through_horizon`` seconds; the
first real scan ends it. Then it publishes a zero velocity, and the watchdog stops the robot as
it always has. ``~/prediction`` messages of predicted steps carry ``predicted: true``;
``/diagnostics`` counts ``dropouts``, ``ride_steps`` and ``ride_time_s``.

Every time here is the node's clock (:meth:`NodeRideThrough.now`), the clock the tick timer and
the watchdog run on: ROS time, which follows ``/clock`` under ``use_sim_time``, so the ride-through
horizon is measured in the same time as the scans (simulated seconds in a simulator).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from diagnostic_msgs.msg import KeyValue

from aisra.control import UNUSABLE_SCAN, Decision
from aisra.errors import AisraError, ModelError
from aisra.forward import STOP, RideConfig, RideThrough, load_forward
from aisra.scan import ScanGeometry, preprocess_scan
from ros_nodes.frames import UNKNOWN_FRAME
from ros_nodes.prediction import prediction_msg

if TYPE_CHECKING:
    from ros_nodes.aisra_node import InferenceNode

PREDICTED_KEY = "predicted"
TICKS_PER_PERIOD = 10


class NodeRideThrough:
    """Built by :func:`setup` when ``forward_model_dir`` is set."""

    def __init__(self, node: InferenceNode, model_dir: str, config: RideConfig) -> None:
        try:
            model = load_forward(model_dir)
        except ModelError as e:
            raise AisraError(f"parameter forward_model_dir: {e}") from None
        beams = node.policy.meta.beams
        if model.beams != beams:
            raise AisraError(
                f"parameter forward_model_dir: the forward model predicts {model.beams} beams, "
                f"the policy reads {beams}"
            )
        tick = model.period / TICKS_PER_PERIOD
        self.node = node
        self.model = model
        self.core = RideThrough(
            model,
            node.controller,
            RideConfig(config.horizon, config.speed_scale, margin=tick),
        )
        self.timer = node.create_timer(tick, self._tick)
        node.get_logger().info(
            f"ride-through on: forward model {model.kind} from {model_dir}, period "
            f"{model.period:g} s, horizon {config.horizon:g} s at speed x"
            f"{config.speed_scale:g}"
        )

    def on_scan(
        self,
        ranges: npt.NDArray[np.float32],
        decision: Decision,
        person: tuple[float, float] | None = None,
    ) -> None:
        """After each real scan's decision: the next scan's prediction (or a reset). While a
        person drives (``person``, their command) the ride-through is off."""
        node = self.node
        geometry: ScanGeometry | None = node._geometry
        if (
            person is not None
            or not node.enabled
            or geometry is None
            or decision.reason in (UNUSABLE_SCAN, UNKNOWN_FRAME)
        ):
            self.core.reset()
            return
        pre = preprocess_scan(ranges, geometry, beams=self.model.beams, invalid_value="range_max")
        r = np.minimum(pre.ranges, np.float32(self.model.range_max))
        self.core.on_real(r, decision.linear, decision.angular, self.now())

    def now(self) -> float:
        """The node's clock in seconds (ROS time: ``/clock`` under ``use_sim_time``)."""
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def holds_watchdog(self) -> bool:
        return self.core.holds_watchdog(self.now())

    def _tick(self) -> None:
        node = self.node
        if not node.enabled:
            self.core.reset()
            return
        action = self.core.tick(self.now())
        if action is None:
            return
        if action == STOP:
            node.get_logger().warning(
                f"ride-through: no scan for {self.core.config.horizon:g} s on predicted scans "
                f"(ride_through_horizon), stopping"
            )
            node.publish_stop()
            return
        assert isinstance(action, Decision)
        if self.core.steps == 1:
            node.get_logger().warning(
                "ride-through: no scan for one scan period, driving on predicted scans"
            )
        stamp = node.get_clock().now().to_msg()
        node._publish_cmd(action.linear, action.angular, stamp)
        if node.prediction_pub.get_subscription_count() > 0:
            msg = prediction_msg(action, stamp, node.policy.classes, node.sha256)
            msg.status[0].values.append(KeyValue(key=PREDICTED_KEY, value="true"))
            node.prediction_pub.publish(msg)

    def diagnostics(self) -> dict[str, str]:
        now = self.now()
        return {
            "forward_model": self.model.kind,
            "riding_through": str(self.core.riding).lower(),
            "dropouts": str(self.core.dropouts),
            "ride_steps": str(self.core.ride_steps),
            "ride_time_s": f"{self.core.ride_seconds(now):.3f}",
        }


def setup(node: InferenceNode) -> NodeRideThrough | None:
    """The ride-through from the node's parameters, or None when ``forward_model_dir`` is ''."""
    s = node.settings
    if not s.forward_model_dir:
        return None
    config = RideConfig(s.ride_through_horizon, s.ride_through_speed_scale)
    return NodeRideThrough(node, s.forward_model_dir, config)
