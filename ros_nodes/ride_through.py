"""The node's ride-through of a laser dropout: the ROS side of :class:`aisra.forward.RideThrough`.

``forward_model: off`` (the default): nothing here runs and the node behaves as before (the
watchdog alone). ``forward_model: rigid``: the forward model is :class:`aisra.forward.RigidForward`
(the last scan moved by the command sent), and everything it needs is taken from what the node
knows, never assumed: the beams from the policy's ``model.json``, ``range_max`` from the scans
(the laser's) and the scan period measured from the scans' arrival on the node's clock
(:class:`aisra.forward.PeriodMeter`: the median of the first :data:`PERIOD_GAPS` gaps). Until
the period is measured the ride-through is not armed (the watchdog alone); the node logs
"ride-through on: …" with each value and its source when it is.

Armed: after every real scan the forward model predicts the next scan; when no scan has come for
one scan period, a timer ticking every tenth of a period feeds the predicted scan to the
controller, whose pipeline scales the policy's command by ``ride_through_speed_scale`` before
the safety monitor acts on it (on the predicted ranges), and publishes it, for at most
``ride_through_horizon`` seconds; the first real scan ends it. Then it publishes a zero velocity,
and the watchdog stops the robot as it always has. ``~/prediction`` messages of predicted steps
carry ``predicted: true``; ``/diagnostics`` adds ``forward_model``, ``ride_period_s`` ('' until
measured), ``riding_through``, ``dropouts``, ``ride_steps`` and ``ride_time_s``.

Every time here is the node's clock (:meth:`NodeRideThrough.now`), the clock the tick timer and
the watchdog run on: ROS time, which follows ``/clock`` under ``use_sim_time``, so the period and
the ride-through horizon are measured in the same time as the scans (simulated seconds in a
simulator).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from diagnostic_msgs.msg import KeyValue

from aisra.control import UNUSABLE_SCAN, Decision
from aisra.errors import AisraError
from aisra.forward import STOP, PeriodMeter, RideConfig, RideThrough, RigidForward
from aisra.scan import ScanGeometry, preprocess_scan
from ros_nodes.frames import UNKNOWN_FRAME
from ros_nodes.prediction import prediction_msg

if TYPE_CHECKING:
    from ros_nodes.aisra_node import InferenceNode

PREDICTED_KEY = "predicted"
TICKS_PER_PERIOD = 10
PERIOD_GAPS = 5  # gaps between real scans whose median is the scan period
IDLE_TICK = 1.0  # s: the tick timer's period until the scan period is measured
RIGID = "rigid"
# Parameters of older releases that no longer exist, and what replaced them.
REMOVED = {
    "forward_model_dir": "the node rides through with forward_model: rigid; no learned forward "
    "model is shipped (none beat rigid: docs/reference/node.md, 'Riding through a laser dropout')",
}


class NodeRideThrough:
    """Built by :func:`setup` when ``forward_model`` is ``rigid``; armed once the scan period
    is measured."""

    def __init__(self, node: InferenceNode, config: RideConfig) -> None:
        config.validate()
        self.node = node
        self.config = config
        self.beams = int(node.policy.meta.beams)
        self.meter = PeriodMeter(PERIOD_GAPS)
        self.model: RigidForward | None = None
        self.core: RideThrough | None = None
        # Made now, on every executor; its period becomes a tenth of the scan period when armed.
        self.timer = node.create_timer(IDLE_TICK, self._tick)
        node.get_logger().info(
            f"ride-through: forward model {RIGID}, horizon {config.horizon:g} s at speed "
            f"x{config.speed_scale:g}; armed once the scan period is measured "
            f"({PERIOD_GAPS} gaps between scans)"
        )

    def _arm(self, period: float, range_max: float) -> RideThrough:
        node = self.node
        self.model = RigidForward(self.beams, period, range_max)
        tick = period / TICKS_PER_PERIOD
        self.core = RideThrough(
            self.model,
            node.controller,
            RideConfig(self.config.horizon, self.config.speed_scale, margin=tick),
        )
        self.timer.timer_period_ns = max(1, round(tick * 1e9))
        self.timer.reset()
        node.get_logger().info(
            f"ride-through on: forward model {RIGID}, period {period:.4g} s (the median of "
            f"{PERIOD_GAPS} gaps between scans), range_max {range_max:g} m (the laser's), "
            f"{self.beams} beams (the policy's), horizon {self.config.horizon:g} s at speed "
            f"x{self.config.speed_scale:g}"
        )
        return self.core

    def on_scan(
        self,
        ranges: npt.NDArray[np.float32],
        decision: Decision,
        person: tuple[float, float] | None = None,
    ) -> None:
        """After each real scan's decision: the next scan's prediction (or a reset). While a
        person drives (``person``, their command) the ride-through is off."""
        node = self.node
        period = self.meter.add(self.now())
        geometry: ScanGeometry | None = node._geometry
        core = self.core
        if core is None:
            if period is None or geometry is None:
                return
            core = self._arm(period, float(geometry.range_max))
        if (
            person is not None
            or not node.enabled
            or geometry is None
            or decision.reason in (UNUSABLE_SCAN, UNKNOWN_FRAME)
        ):
            core.reset()
            return
        assert self.model is not None
        pre = preprocess_scan(ranges, geometry, beams=self.beams, invalid_value="range_max")
        r = np.minimum(pre.ranges, np.float32(self.model.range_max))
        core.on_real(r, decision.linear, decision.angular, self.now())

    def now(self) -> float:
        """The node's clock in seconds (ROS time: ``/clock`` under ``use_sim_time``)."""
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def holds_watchdog(self) -> bool:
        return self.core is not None and self.core.holds_watchdog(self.now())

    def _tick(self) -> None:
        node = self.node
        core = self.core
        if core is None:
            return
        if not node.enabled:
            core.reset()
            return
        action = core.tick(self.now())
        if action is None:
            return
        if action == STOP:
            node.get_logger().warning(
                f"ride-through: no scan for {core.config.horizon:g} s on predicted scans "
                f"(ride_through_horizon), stopping"
            )
            node.publish_stop()
            return
        assert isinstance(action, Decision)
        if core.steps == 1:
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
        core = self.core
        period = self.meter.period
        return {
            "forward_model": RIGID,
            "ride_period_s": "" if period is None else f"{period:.4f}",
            "riding_through": str(core is not None and core.riding).lower(),
            "dropouts": str(0 if core is None else core.dropouts),
            "ride_steps": str(0 if core is None else core.ride_steps),
            "ride_time_s": f"{0.0 if core is None else core.ride_seconds(self.now()):.3f}",
        }


def removed_parameters(given: object) -> None:
    """:class:`AisraError` for a parameter of an older release (:data:`REMOVED`) in ``given``
    (the node's parameter overrides): set, it would be ignored without a word."""
    for name, instead in REMOVED.items():
        if isinstance(given, dict) and name in given:
            raise AisraError(f"parameter {name} no longer exists: {instead}")


def setup(node: InferenceNode) -> NodeRideThrough | None:
    """The ride-through from the node's parameters, or None when ``forward_model`` is off."""
    removed_parameters(getattr(node, "_parameter_overrides", None))  # rclpy's, all distros
    s = node.settings
    if s.forward_model == "off":
        return None
    if s.forward_model != RIGID:  # the schema's choices; a new one needs its model here
        raise AisraError(f"parameter forward_model: {s.forward_model!r} has no forward model")
    return NodeRideThrough(node, RideConfig(s.ride_through_horizon, s.ride_through_speed_scale))
