"""Talk to a running ``aisra-node`` over DDS from this process (needs rclpy).

:class:`ScanClient` is a small rclpy node in the calling process: it publishes LaserScans
(ranges + :class:`~aisra.scan.ScanGeometry` + stamp) and collects what the node publishes on
``cmd_vel`` (Twist or TwistStamped), ``~/prediction`` and ``/diagnostics``; with
``clock=True`` it also publishes ``/clock`` (:meth:`ScanClient.publish_clock`) for a node run
with ``use_sim_time``. It reads, sets and describes the node's parameters over their services.
:meth:`ScanClient.request` publishes one scan and returns the command that answered it: for
TwistStamped the one with the scan's stamp; for plain Twist the first Twist after the scan
whose value equals the command in the scan's ``~/prediction`` (matched by stamp), so a
watchdog zero in between is never taken for a moving answer. Times are ``time.perf_counter_ns``,
taken just before publishing and in the receiving callback.

The client spins only inside its own calls (no thread), in its own rclpy context.

    with NodeProcess(params={"model_dir": str(model)}) as node, ScanClient() as client:
        client.wait_connected()
        reply = client.request(ranges, geometry)
        print(reply.command.linear, reply.latency_ns)
"""

from __future__ import annotations

import array
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_srvs.srv import SetBool

from aisra.scan import ScanGeometry
from aisra.stamps import ns_to_stamp, stamp_to_ns
from harness.process import default_domain_id, ros_environment
from ros_nodes.interface import DIAGNOSTIC_NAME, NODE_NAME
from ros_nodes.prediction import PREDICTION_NAME, Prediction, read_prediction

T = TypeVar("T")
NODE = f"/{NODE_NAME}"
# s before the first scan after wait_connected is sent again (see ScanClient.request)
FIRST_CONTACT_RETRY = 2.0


@dataclass(frozen=True)
class CmdVel:
    """One message received on ``cmd_vel``; ``stamp_ns`` is None for a plain Twist."""

    linear: float
    angular: float
    stamp_ns: int | None
    received_ns: int


@dataclass(frozen=True)
class Reply:
    """The answer to one scan: the command, its prediction (if collected) and the latency."""

    stamp_ns: int
    sent_ns: int
    command: CmdVel
    prediction: Prediction | None

    @property
    def latency_ns(self) -> int:
        return self.command.received_ns - self.sent_ns


def scan_msg(
    ranges: npt.ArrayLike,
    geometry: ScanGeometry,
    stamp_ns: int,
    frame_id: str = "base_scan",
    scan_time: float = 0.2,
) -> LaserScan:
    """A sensor_msgs/LaserScan with ``ranges`` laid out as ``geometry`` says."""
    msg = LaserScan()
    ns_to_stamp(stamp_ns, msg.header.stamp)
    msg.header.frame_id = frame_id
    msg.angle_min = float(geometry.angle_min)
    msg.angle_increment = float(geometry.angle_increment)
    msg.angle_max = float(geometry.angle_min + (geometry.count - 1) * geometry.angle_increment)
    msg.range_min = float(geometry.range_min)
    msg.range_max = float(geometry.range_max)
    msg.scan_time = scan_time
    msg.time_increment = scan_time / max(geometry.count, 1)
    msg.ranges = array.array("f", np.ascontiguousarray(ranges, dtype=np.float32).tobytes())
    return msg


class ScanClient:
    """A client node in this process: publishes scans, collects commands and predictions.

    ``stamped`` must match the node's ``use_stamped``. Topic names are as the node sees them
    after its remaps. ``clock`` makes a ``/clock`` publisher for a node with ``use_sim_time``
    (:meth:`wait_connected` then also waits for the node's ``/clock`` subscription).
    The client sets this process's ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (rmw
    reads them from the environment).
    """

    def __init__(
        self,
        *,
        scan_topic: str = "scan",
        cmd_topic: str = "cmd_vel",
        stamped: bool = False,
        node: str = NODE,
        domain_id: int | None = None,
        name: str = "aisra_test_client",
        clock: bool = False,
    ) -> None:
        self.domain_id = default_domain_id() if domain_id is None else domain_id
        os.environ.update(ros_environment(self.domain_id, base={}))
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        self.stamped = stamped
        self.node_name = node
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.commands: list[CmdVel] = []  # in arrival order
        self.stamped_commands: dict[int, CmdVel] = {}  # TwistStamped by stamp (the first)
        self.predictions: dict[int, Prediction] = {}
        self.diagnostics: list[dict[str, str]] = []
        self._last_stamp = 0
        self._answered = False  # the node answered a scan since wait_connected
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.scan_pub = self.node.create_publisher(LaserScan, scan_topic, 10)
        self.cmd_sub = self.node.create_subscription(
            TwistStamped if stamped else Twist, cmd_topic, self._on_cmd, reliable
        )
        self.prediction_sub = self.node.create_subscription(
            DiagnosticArray, f"{node}/prediction", self._on_prediction, reliable
        )
        self.diagnostics_sub = self.node.create_subscription(
            DiagnosticArray, "/diagnostics", self._on_diagnostics, 10
        )
        self.enable_client = self.node.create_client(SetBool, f"{node}/enable")
        self.param_client = self.node.create_client(GetParameters, f"{node}/get_parameters")
        self.set_param_client = self.node.create_client(SetParameters, f"{node}/set_parameters")
        self.describe_client = self.node.create_client(
            DescribeParameters, f"{node}/describe_parameters"
        )
        self.clock_pub = self.node.create_publisher(Clock, "/clock", 10) if clock else None

    # -- callbacks -------------------------------------------------------------------------

    def _on_cmd(self, msg: Twist | TwistStamped) -> None:
        now = time.perf_counter_ns()
        if isinstance(msg, TwistStamped):
            twist, stamp = msg.twist, stamp_to_ns(msg.header.stamp)
        else:
            twist, stamp = msg, None
        cmd = CmdVel(twist.linear.x, twist.angular.z, stamp, now)
        self.commands.append(cmd)
        if stamp is not None:
            self.stamped_commands.setdefault(stamp, cmd)

    def _on_prediction(self, msg: DiagnosticArray) -> None:
        if msg.status and msg.status[0].name == PREDICTION_NAME:
            p = read_prediction(msg)
            self.predictions[p.stamp_ns] = p
            self._answered = True

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == DIAGNOSTIC_NAME:
                values = {kv.key: kv.value for kv in status.values}
                values["level"] = str(int.from_bytes(status.level, "little"))
                values["message"] = status.message
                self.diagnostics.append(values)

    # -- waiting ---------------------------------------------------------------------------

    def spin(self, seconds: float) -> None:
        """Process callbacks for ``seconds``."""
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(left, 0.05))

    def wait_for(self, get: Callable[[], T | None], timeout: float, what: str = "it") -> T:
        """Spin until ``get()`` returns something other than None; TimeoutError after timeout."""
        deadline = time.monotonic() + timeout
        while True:
            value = get()
            if value is not None:
                return value
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")
            self.executor.spin_once(timeout_sec=min(left, 0.05))

    def wait_for_diagnostics(
        self, condition: Callable[[dict[str, str]], bool], timeout: float, what: str = "it"
    ) -> dict[str, str]:
        """Spin until a ``/diagnostics`` message from now on satisfies ``condition``; its
        values. An event of the node's (its diagnostics timer), not a wall-clock sleep."""
        self.diagnostics.clear()

        def found() -> dict[str, str] | None:
            while self.diagnostics:
                values = self.diagnostics.pop(0)
                if condition(values):
                    return values
            return None

        return self.wait_for(found, timeout, what)

    def wait_connected(self, timeout: float = 20.0) -> None:
        """Until the node subscribes to our scans (and clock) and we hear its cmd_vel and
        prediction."""

        def connected() -> bool | None:
            ok = (
                self.scan_pub.get_subscription_count() > 0
                and self.cmd_sub.get_publisher_count() > 0
                and self.prediction_sub.get_publisher_count() > 0
                and (self.clock_pub is None or self.clock_pub.get_subscription_count() > 0)
            )
            return True if ok else None

        self.wait_for(connected, timeout, "the node's topics")
        self._answered = False

    # -- talking to the node ---------------------------------------------------------------

    def next_stamp(self) -> int:
        """A stamp (ns, wall clock) later than every stamp this client sent."""
        self._last_stamp = max(time.time_ns(), self._last_stamp + 1)
        return self._last_stamp

    def publish_scan(
        self,
        ranges: npt.ArrayLike,
        geometry: ScanGeometry,
        stamp_ns: int | None = None,
        frame_id: str = "base_scan",
    ) -> tuple[int, int]:
        """Publish one scan; return ``(stamp_ns, sent_ns)`` (sent: perf_counter_ns)."""
        stamp = self.next_stamp() if stamp_ns is None else int(stamp_ns)
        self._last_stamp = max(self._last_stamp, stamp)
        msg = scan_msg(ranges, geometry, stamp, frame_id)
        sent = time.perf_counter_ns()
        self.scan_pub.publish(msg)
        return stamp, sent

    def publish_clock(self, time_ns: int) -> None:
        """Publish ``time_ns`` (ROS time, ns) on ``/clock``; needs ``clock=True``."""
        if self.clock_pub is None:
            raise RuntimeError("this ScanClient has no /clock publisher (make it with clock=True)")
        msg = Clock()
        ns_to_stamp(int(time_ns), msg.clock)
        self.clock_pub.publish(msg)

    def prediction_for(self, stamp_ns: int, timeout: float = 10.0) -> Prediction:
        return self.wait_for(
            lambda: self.predictions.get(stamp_ns), timeout, f"the prediction of scan {stamp_ns}"
        )

    def command_for(self, stamp_ns: int, sent_ns: int, timeout: float = 10.0) -> Reply:
        """The command that answered the scan stamped ``stamp_ns`` (see the module doc)."""
        if self.stamped:
            cmd = self.wait_for(
                lambda: self.stamped_commands.get(stamp_ns),
                timeout,
                f"the TwistStamped of scan {stamp_ns}",
            )
            return Reply(stamp_ns, sent_ns, cmd, self.predictions.get(stamp_ns))
        pred = self.prediction_for(stamp_ns, timeout)
        cmd = self.wait_for(
            lambda: next(
                (
                    c
                    for c in self.commands
                    if c.received_ns >= sent_ns
                    and c.linear == pred.linear
                    and c.angular == pred.angular
                ),
                None,
            ),
            timeout,
            f"the Twist of scan {stamp_ns}",
        )
        return Reply(stamp_ns, sent_ns, cmd, pred)

    def request(
        self,
        ranges: npt.ArrayLike,
        geometry: ScanGeometry,
        stamp_ns: int | None = None,
        timeout: float = 10.0,
        frame_id: str = "base_scan",
    ) -> Reply:
        """Publish one scan (from ``frame_id``) and wait for the command that answers it.

        The first scan after :meth:`wait_connected` is sent again every
        :data:`FIRST_CONTACT_RETRY` s until the node answers one: our publisher counts the
        node's subscription as soon as it has discovered it, but the node's best-effort
        subscription drops what comes before it has discovered our publisher in turn.
        """
        stamp, sent = self.publish_scan(ranges, geometry, stamp_ns, frame_id)
        deadline = time.monotonic() + timeout
        while not self._answered:
            left = deadline - time.monotonic()
            try:
                self.wait_for(
                    lambda: True if self._answered else None,
                    min(FIRST_CONTACT_RETRY, max(left, 0.0)),
                    f"an answer to the first scan {stamp}",
                )
            except TimeoutError:
                if time.monotonic() >= deadline:
                    raise
                stamp, sent = self.publish_scan(ranges, geometry, stamp_ns, frame_id)
        return self.command_for(stamp, sent, max(deadline - time.monotonic(), 0.0) + 1e-3)

    def clear(self) -> None:
        """Forget the commands, predictions and diagnostics collected so far."""
        self.commands.clear()
        self.stamped_commands.clear()
        self.predictions.clear()
        self.diagnostics.clear()

    def _call(self, client: Any, request: Any, timeout: float) -> Any:
        self.wait_for(lambda: True if client.service_is_ready() else None, timeout, client.srv_name)
        future = client.call_async(request)
        return self.wait_for(
            lambda: future.result() if future.done() else None, timeout, client.srv_name
        )

    def set_enabled(self, enabled: bool, timeout: float = 10.0) -> SetBool.Response:
        """Call the node's ``~/enable``."""
        return self._call(self.enable_client, SetBool.Request(data=enabled), timeout)

    def get_parameters(self, names: Sequence[str], timeout: float = 10.0) -> dict[str, Any]:
        """The node's parameter values as Python values; None for an unset one."""
        values: dict[str, Any] = {}
        for name in names:  # one call each: the service leaves unset parameters out
            response = self._call(self.param_client, GetParameters.Request(names=[name]), timeout)
            got = response.values
            values[name] = parameter_value_to_python(got[0]) if got else None
        return values

    def set_parameters(
        self, values: Mapping[str, Any], timeout: float = 10.0
    ) -> list[tuple[bool, str]]:
        """Set the node's parameters (one SetParameters call); ``(successful, reason)`` each.

        Python types pick the parameter type: write doubles as floats (``1.0``, not ``1``).
        """
        request = SetParameters.Request(
            parameters=[Parameter(n, value=v).to_parameter_msg() for n, v in values.items()]
        )
        response = self._call(self.set_param_client, request, timeout)
        return [(r.successful, r.reason) for r in response.results]

    def describe_parameters(
        self, names: Sequence[str], timeout: float = 10.0
    ) -> dict[str, ParameterDescriptor]:
        """The node's descriptors of ``names`` (description, read-only flag, ranges)."""
        request = DescribeParameters.Request(names=list(names))
        response = self._call(self.describe_client, request, timeout)
        return {d.name: d for d in response.descriptors}

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> ScanClient:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


__all__ = ["CmdVel", "Reply", "ScanClient", "scan_msg"]
