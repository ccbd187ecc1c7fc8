"""``aisra-node``: the rclpy node ``aisra_inference`` that drives from an ONNX policy.

``scan`` (sensor_msgs/LaserScan, sensor-data QoS) in; ``cmd_vel`` (geometry_msgs/Twist, or
TwistStamped with ``use_stamped``) out; ``~/enable`` (std_srvs/SetBool); ``~/prediction`` (see
:mod:`ros_nodes.prediction`); ``/diagnostics``. The decisions are
:class:`aisra.control.Controller`'s; this module is only the ROS plumbing around it.
The control parameters and ``scan_timeout`` can be set at run time (checked by
:func:`ros_nodes.params.read_settings`, as at start-up); the others are read-only.
Each scan is expressed in ``base_frame`` before the controller sees it (the laser's mounting,
from TF or the ``laser_*`` parameters: :mod:`ros_nodes.frames`), so the model input and the stop
zone are the robot's whichever way the laser faces; the transformed geometry is cached, so this
costs nothing per scan unless an offset is applied.
Runtime imports: numpy, onnxruntime, rclpy, the message packages and ``aisra``.
"""

from __future__ import annotations

import array
import gc
import signal
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist, TwistStamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import LaserScan
from std_srvs.srv import SetBool
from visualization_msgs.msg import MarkerArray

from aisra.adaptive_policy import AdaptivePolicy, adaptable
from aisra.artifact import read_meta
from aisra.control import EVENT_STAGES, UNUSABLE_SCAN, Controller, Decision
from aisra.errors import AisraError
from aisra.labels import CLASS_NAMES
from aisra.policy import OnnxPolicy
from aisra.safety_geometry import safety_shapes
from aisra.scan import ScanGeometry
from aisra.settings import UNSET_IN_FILE, VELOCITY_PREFIX, Settings
from ros_nodes import ride_through
from ros_nodes.frames import (
    UNKNOWN_FRAME,
    FrameMounting,
    FrameResolver,
    model_reprojected,
    recorded_mountings,
    tf_lookup,
)
from ros_nodes.interface import DIAGNOSTIC_NAME, NODE_NAME, READY_MESSAGE
from ros_nodes.markers import MarkerMaker, MarkerThrottle, encoding_problem
from ros_nodes.params import (
    PARAMS,
    TABLE,
    ParamSpec,
    help_text,
    is_node_parameter,
    read_settings,
    velocity_description,
    wants_help,
    widened,
)
from ros_nodes.prediction import prediction_msg
from ros_nodes.stats import LatencyWindow
from ros_nodes.teleop import Teleop


class InferenceNode(Node):
    """The node. Build it with :func:`create_node`; a bad parameter or model raises AisraError."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        self.settings = self._declare_and_read()
        self._load()
        self._open_publishers()
        self._start()
        self._watch_parameters()
        self._announce()

    # -- the phases of start-up: ros_nodes.lifecycle_node runs them one transition at a time --

    def _load(self) -> None:
        """Load and check the model; make the controller and the laser's mounting (no topics)."""
        s = self.settings
        self.policy = (
            AdaptivePolicy(
                s.model_dir,
                s.providers,
                s.intra_op_threads,
                forgetting=s.adapt_forgetting,
                alpha=s.adapt_alpha,
                max_drift=s.adapt_max_drift,
                replay=s.adapt_replay,
                accept_every=s.adapt_accept_every,
                tolerance=s.adapt_tolerance,
            )
            if adaptable(read_meta(s.model_dir))
            else OnnxPolicy(s.model_dir, s.providers, s.intra_op_threads)
        )
        self.controller = Controller(self.policy, s)
        self.sha256 = self.policy.meta.onnx_sha256
        self.enabled = s.start_enabled
        self.watchdog_events = 0
        self.scan_errors = 0
        self.watchdog_tripped = False
        self._geometry_key: tuple[float, float, int, float, float] | None = None
        self._geometry: ScanGeometry | None = None
        # How the scans' laser differs from the one the model was trained on ('' : it does not).
        self.laser_warning = ""
        # The laser's mounting: resolved when a scan's frame_id changes, not per scan.
        lookup = tf_lookup(self) if s.use_tf else None
        recorded = recorded_mountings(self.policy.meta.training)
        self._no_tf = s.use_tf and lookup is None
        self.frames = FrameResolver(
            s.base_frame,
            s.mounting(),
            lookup=lookup,
            model_reprojected=model_reprojected(self.policy.meta.training),
            log=self._log,
            recorded=recorded,
            explicit=self._laser_given(),
        )
        self._frame: str | None = None  # the frame_id of the last scan that was resolved
        self._frame_mounting: FrameMounting | None = None
        self._frame_error = ""  # set while scans come from a frame that cannot be resolved
        self.frame_errors = 0
        self._latency = LatencyWindow()
        self._window_scans = 0
        self._window_unusable = 0
        self._window_start = time.monotonic()
        self._markers = MarkerThrottle()
        self._marker_maker = MarkerMaker()
        # ~/markers are written serialised: off, with the reason, if rclpy reads them otherwise
        self._markers_problem = encoding_problem()
        if self._markers_problem:
            self.get_logger().warning(f"~/markers off: {self._markers_problem}")
        self._mounting_text = self._mounting_sources(lookup, recorded)

    def _open_publishers(self) -> None:
        s = self.settings
        cmd_type = TwistStamped if s.use_stamped else Twist
        self.cmd_pub = self.create_publisher(cmd_type, "cmd_vel", 10)
        self.prediction_pub = self.create_publisher(DiagnosticArray, "~/prediction", 10)
        self.markers_pub = self.create_publisher(MarkerArray, "~/markers", 10)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)

    def _start(self) -> None:
        """Subscribe and serve: scans, the watchdog, diagnostics, ~/enable, teleop, ride-through."""
        s = self.settings
        self.scan_sub = self.create_subscription(
            LaserScan, "scan", self._on_scan, qos_profile_sensor_data
        )
        self.enable_srv = self.create_service(SetBool, "~/enable", self._on_enable)
        # Reset on every scan, so it fires scan_timeout after the last one (and every
        # scan_timeout after that while none arrive).
        self.watchdog = self.create_timer(s.scan_timeout, self._on_watchdog)
        self.diagnostics_timer = self.create_timer(s.diagnostics_period, self._on_diagnostics)
        # Riding through a laser dropout on predicted scans (off unless forward_model: rigid).
        self.ride = ride_through.setup(self)

        self._warn_unused_overrides(s)
        self.teleop = Teleop(self)  # teleop input, learning from it: ros_nodes.teleop

    def _watch_parameters(self) -> None:
        # Registered after declaring, so it sees only run-time sets.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if hasattr(self, "add_pre_set_parameters_callback"):  # rclpy since Jazzy
            self.add_pre_set_parameters_callback(self._widen_sets)

    def _announce(self) -> None:
        """The ready line (harness.process waits for it)."""
        s = c = self.settings
        cmd_kind = "TwistStamped" if s.use_stamped else "Twist"
        self.get_logger().info(
            f"{READY_MESSAGE}: model {s.model_dir} classes {','.join(self.policy.classes)} "
            f"beams {self.policy.meta.beams} kind {self.policy.meta.kind} sha256 {self.sha256} "
            f"providers {','.join(self.policy.providers)}; "
            f"{self.scan_sub.topic_name} -> {self.cmd_pub.topic_name} ({cmd_kind}); "
            f"stop zone {c.stop_distance:g} m within ±{c.stop_half_angle:.4g} rad; "
            f"in {s.base_frame}, laser mounting from {self._mounting_text}"
            f"{' (no TF: tf2_ros cannot be imported)' if self._no_tf else ''}; "
            f"watchdog {s.scan_timeout:g} s; executor {s.executor}; "
            f"{'enabled' if self.enabled else 'disengaged'}"
        )

    # -- parameters ------------------------------------------------------------------------

    def _laser_given(self) -> bool:
        """Whether a ``laser_*`` parameter was given (command line or parameter file): only then
        is it the person's word against ``model.json``'s mounting (ros_nodes.frames)."""
        given = getattr(self, "_parameter_overrides", None) or {}  # rclpy's, all distros
        return any(name in given for name in UNSET_IN_FILE)

    def _mounting_sources(self, lookup: object, recorded: dict[str, Any]) -> str:
        s = self.settings
        parts = ["TF"] if lookup is not None else []
        if self.frames.explicit:
            parts.append(f"the laser_* parameters ({s.mounting().describe()})")
        if recorded:
            frames = ", ".join(f"{f!r} {m.describe()}" for f, m in sorted(recorded.items()))
            parts.append(f"model.json ({frames})")
        if not self.frames.explicit and not recorded:
            parts.append(f"the laser_* defaults ({s.mounting().describe()}): nothing recorded")
        return ", else ".join(parts)

    def _widen_overrides(self) -> None:
        """An integer given for a double (``-p stop_distance:=1``) becomes the double it means
        before the parameters are declared (:func:`ros_nodes.params.widened`)."""
        given = getattr(self, "_parameter_overrides", None)  # rclpy's, all distros
        if not isinstance(given, dict):
            return
        for name, p in list(given.items()):
            w = widened(name, p.value)
            if w is not None:
                given[name] = Parameter(name, value=w)
                self.get_logger().info(f"parameter {name}: {_shown(p.value)} read as {w}")

    def _widen_sets(self, params: list[Parameter]) -> list[Parameter]:
        """Before rclpy checks a run-time set: widen integers given for doubles, and name the
        parameter of any other wrong type in the log (rclpy's refusal does not)."""
        out = []
        for p in params:
            w = widened(p.name, p.value) if is_node_parameter(p.name) else None
            if w is not None:
                self.get_logger().info(f"parameter {p.name}: {_shown(p.value)} read as {w}")
                p = Parameter(p.name, value=w)
            elif p.name in PARAMS and p.type_ != Parameter.Type.NOT_SET:
                want = Parameter.Type.from_parameter_value(PARAMS[p.name].default)
                if p.type_ != want:
                    self.get_logger().warning(
                        f"parameter {p.name}: refused {_shown(p.value)!r}, a "
                        f"{p.type_.name.lower()}: it takes a {want.name.lower()}"
                    )
            out.append(p)
        return out

    def _declare_and_read(self) -> Settings:
        self._widen_overrides()
        try:
            for spec in TABLE:
                self.declare_parameter(spec.name, spec.default, descriptor(spec))
            for cls in CLASS_NAMES:
                self.declare_parameter(
                    VELOCITY_PREFIX + cls,
                    Parameter.Type.DOUBLE_ARRAY,
                    ParameterDescriptor(description=velocity_description(cls)),
                )
        except ParameterException as e:
            text = str(e.args[0]) if e.args else str(e)
            if "expecting type 'DOUBLE" in text:
                text += " (write doubles with a decimal point: 1.0, not 1)"
            raise AisraError(f"bad parameter: {text}") from None
        return self._read_settings()

    def _read_settings(self, changes: Sequence[Parameter] = ()) -> Settings:
        """The settings from the current parameters with ``changes`` applied (not stored)."""
        new = {p.name: p for p in changes}

        def param(name: str) -> Parameter:
            return new[name] if name in new else self.get_parameter_or(name)

        overrides: dict[str, Any] = {}
        for cls in CLASS_NAMES:
            p = param(VELOCITY_PREFIX + cls)
            if p.type_ != Parameter.Type.NOT_SET:
                overrides[cls] = p.value
        return read_settings(lambda n: param(n).value, overrides)

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """A run-time set: check it as at start-up, then use it from the next scan.

        rclpy has already refused read-only parameters, wrong types and values out of range.
        """
        ours = [p for p in params if is_node_parameter(p.name)]
        if not ours:
            return SetParametersResult(successful=True)
        try:
            self._apply(self._read_settings(ours))
        except AisraError as e:
            return SetParametersResult(successful=False, reason=str(e))
        except (MemoryError, ValueError) as e:  # e.g. a vote window too large to allocate
            return SetParametersResult(successful=False, reason=f"cannot apply: {e}")
        changed = ", ".join(f"{p.name}={_shown(p.value)}" for p in ours)
        self.get_logger().info(f"parameters set: {changed}")
        return SetParametersResult(successful=True)

    def _apply(self, s: Settings) -> None:
        """Swap in new settings (only the live ones can differ from the current ones)."""
        self.controller.reconfigure(s)
        self.teleop.configure(s)
        if s.scan_timeout != self.settings.scan_timeout:
            self.watchdog.timer_period_ns = round(s.scan_timeout * 1e9)
            self.watchdog.reset()
        old, self.settings = self.settings, s
        self._warn_unused_overrides(s, old)

    def _warn_unused_overrides(self, s: Settings, old: Settings | None = None) -> None:
        unused = sorted(set(s.velocities) - set(self.policy.classes))
        if old is not None:
            unused = [c for c in unused if c not in old.velocities]
        if unused:
            self.get_logger().warning(
                f"velocity override(s) for {', '.join(unused)} unused: the model has no such class"
            )

    # -- the scan path ---------------------------------------------------------------------

    def _scan_geometry(self, msg: LaserScan) -> ScanGeometry:
        """The scan's geometry in the base frame (cached while the geometry and frame stay)."""
        key = (msg.angle_min, msg.angle_increment, len(msg.ranges), msg.range_min, msg.range_max)
        if key != self._geometry_key or self._geometry is None:
            self._geometry_key = key
            raw = ScanGeometry.from_msg(msg)
            self._check_laser(raw)
            fm = self._frame_mounting
            self._geometry = raw if fm is None else fm.mounting.geometry(raw, offset=fm.offset)
        return self._geometry

    def _check_laser(self, raw: ScanGeometry) -> None:
        """Warn, once per change, where the scans' laser differs from the model's training laser
        (model.json ``laser``); a laser that reaches further is read as the training laser would
        have seen the world (:meth:`aisra.artifact.TrainingLaser.onto`)."""
        laser = self.policy.laser
        text = "; ".join(laser.mismatches(raw)) if laser is not None else ""
        if text != self.laser_warning:
            self.laser_warning = text
            if text:
                self.get_logger().warning(
                    f"the laser differs from the one the model was trained on: {text}"
                )

    def _resolve_frame(self, frame_id: str) -> bool:
        """Switch to ``frame_id``'s mounting; False (stop) when it cannot be resolved."""
        fm = self.frames.resolve(frame_id)
        if fm is None:
            self._frame = None
            if not self.frames.waiting_for_tf:
                self.frame_errors += 1
                if self._frame_error != self.frames.last_error:
                    self._frame_error = self.frames.last_error
                    self.get_logger().error(self._frame_error)
            return False
        if self._frame_error:
            self.get_logger().info(f"scans from a known frame again: {fm.frame_id!r}")
        self._frame, self._frame_mounting, self._frame_error = frame_id, fm, ""
        self._geometry_key = None  # recompute the geometry in the new mounting
        return True

    def _log(self, level: str, text: str) -> None:
        getattr(self.get_logger(), level)(text)

    def _on_scan(self, msg: LaserScan) -> None:
        t0 = time.perf_counter_ns()
        self.watchdog.reset()
        if self.watchdog_tripped:
            self.watchdog_tripped = False
            self.get_logger().info("scans resumed")
        ranges = msg.ranges
        r = (
            np.frombuffer(ranges, dtype=np.float32)
            if getattr(ranges, "typecode", None) == "f"
            else np.asarray(ranges, dtype=np.float32)
        )
        person = self.teleop.command()  # the person's command while they drive, else None
        try:
            if msg.header.frame_id != self._frame and not self._resolve_frame(msg.header.frame_id):
                decision = self.controller.stop(UNKNOWN_FRAME)
            else:
                stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                # every source, the person's too, passes the controller's safety monitor
                decision = self.controller.step(r, self._scan_geometry(msg), stamp, person)
        except Exception as e:  # never let one scan kill the node (and its watchdog)
            self.scan_errors += 1
            self.get_logger().error(
                f"scan callback failed, stopping: {type(e).__name__}: {e}",
                throttle_duration_sec=5.0,
            )
            decision = self.controller.stop(UNUSABLE_SCAN)
        if person is not None:
            if self.settings.teleop_forward:  # else a twist_mux forwards the person's command
                self._publish_cmd(decision.linear, decision.angular, msg.header.stamp)
        elif self.enabled:
            self._publish_cmd(decision.linear, decision.angular, msg.header.stamp)
        # Latency: scan callback to command published (the prediction is bookkeeping).
        self._latency.add(time.perf_counter_ns() - t0)
        if person is not None:
            self.teleop.learn(decision)  # after publishing: learning never delays a command
        self._window_scans += 1
        self._window_unusable += decision.reason == UNUSABLE_SCAN
        if self.ride is not None:
            self.ride.on_scan(r, decision, person)
        if self.prediction_pub.get_subscription_count() > 0:
            self.prediction_pub.publish(
                prediction_msg(decision, msg.header.stamp, self.policy.classes, self.sha256)
            )
        if (
            self.settings.markers_rate > 0.0
            and not self._markers_problem
            and self.markers_pub.get_subscription_count() > 0
        ):
            self._publish_markers(decision, msg)

    def _publish_markers(self, decision: Decision, msg: LaserScan) -> None:
        """``~/markers`` for this scan, at most ``markers_rate`` a second by scan stamp."""
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        rate = self.settings.markers_rate
        if self._frame is None or not self._markers.due(stamp, rate):
            return  # no frame resolved: no geometry in the base frame to draw in
        try:  # after the command went out; a drawing never stops the node
            shapes = safety_shapes(self.controller, decision)
            base = self.settings.base_frame
            sec_ns = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            markers = self._marker_maker.array(shapes, base, sec_ns, stamp)
            if markers is not None:  # else nothing changed: RViz shows them still
                self.markers_pub.publish(markers)  # serialised: rclpy sends the bytes
        except Exception as e:
            self.get_logger().error(
                f"~/markers failed: {type(e).__name__}: {e}", throttle_duration_sec=5.0
            )

    def _publish_cmd(self, linear: float, angular: float, stamp: Time | None = None) -> None:
        if self.settings.use_stamped:
            msg = TwistStamped()
            msg.header.stamp = stamp if stamp is not None else self.get_clock().now().to_msg()
            msg.header.frame_id = self.settings.frame_id
            twist = msg.twist
        else:
            msg = Twist()
            twist = msg
        twist.linear.x = linear
        twist.angular.z = angular
        self.cmd_pub.publish(msg)

    def driving(self) -> bool:
        """Whether the node's commands go out (so a zero is owed when it stops)."""
        return self.enabled

    def publish_stop(self) -> Decision:
        """Publish a zero velocity (stamped now) and reset the controller."""
        decision = self.controller.stop()
        self._publish_cmd(0.0, 0.0)
        return decision

    # -- watchdog, enable, diagnostics -----------------------------------------------------

    def _on_watchdog(self) -> None:
        if self.ride is not None and self.ride.holds_watchdog():
            return  # driving on predicted scans, within the blind horizon
        if not self.watchdog_tripped:
            self.watchdog_tripped = True
            self.watchdog_events += 1
            self.get_logger().warning(
                f"watchdog: no scan on {self.scan_sub.topic_name} for "
                f"{self.settings.scan_timeout:g} s, stopping until scans resume"
            )
        if self.enabled:
            self.publish_stop()
        else:
            self.controller.reset()

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        was = self.enabled
        self.enabled = bool(request.data)
        self.controller.reset()
        if was and not self.enabled:
            self.publish_stop()
        state = "engaged" if self.enabled else "disengaged"
        self.get_logger().info(state if was != self.enabled else f"already {state}")
        response.success = True
        response.message = state
        return response

    def _on_diagnostics(self) -> None:
        now = time.monotonic()
        elapsed = max(now - self._window_start, 1e-9)
        lat = self._latency.take()
        stats = self.controller.stats
        if self._frame_error:
            level, message = DiagnosticStatus.ERROR, self._frame_error
        elif self._frame is None and self.frames.waiting_for_tf:
            level, message = DiagnosticStatus.WARN, "waiting for the laser's TF (stopped)"
        elif self.watchdog_tripped:
            level, message = DiagnosticStatus.WARN, "no scans (watchdog)"
        elif self._window_unusable:
            level, message = DiagnosticStatus.WARN, "rejecting unusable scans"
        elif self.frames.warning:
            level, message = DiagnosticStatus.WARN, self.frames.warning
        elif self.laser_warning:
            level, message = DiagnosticStatus.WARN, f"laser differs: {self.laser_warning}"
        else:
            level, message = DiagnosticStatus.OK, "driving" if self.enabled else "disengaged"
        values = {
            "scan_rate_hz": f"{self._window_scans / elapsed:.2f}",
            "latency_p50_ms": f"{lat.p50_ms:.3f}",
            "latency_p99_ms": f"{lat.p99_ms:.3f}",
            "scans": str(stats.scans),
            "scans_rejected": str(stats.unusable),
            **{f"{stage}_events": str(stats.events[stage]) for stage in EVENT_STAGES},
            "watchdog_events": str(self.watchdog_events),
            "scan_errors": str(self.scan_errors),
            "model_kind": self.policy.meta.kind,
            "state_resets": str(self.controller.state_resets),
            "frame_errors": str(self.frame_errors),
            "base_frame": self.settings.base_frame,
            "scan_frame": "" if self._frame is None else self._frame,
            "mounting_warning": self.frames.warning,
            "laser_warning": self.laser_warning,
            "mounting": (
                ""
                if self._frame_mounting is None
                else self._frame_mounting.describe(self.settings.base_frame)
            ),
            "enabled": str(self.enabled).lower(),
            "model_sha256": self.sha256,
            "classes": ",".join(self.policy.classes),
            "providers": ",".join(self.policy.providers),
        } | self.teleop.diagnostics()
        if self.ride is not None:
            values |= self.ride.diagnostics()
        status = DiagnosticStatus(
            level=level, name=DIAGNOSTIC_NAME, message=message, hardware_id=self.sha256
        )
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self.diagnostics_pub.publish(msg)
        self._window_start = now
        self._window_scans = 0
        self._window_unusable = 0


def _shown(value: object) -> object:
    """A parameter value for the log (an array as a list)."""
    return list(value) if isinstance(value, array.array) else value


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of a table entry: description, read-only flag and range."""
    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.limits is not None:
        low, high = spec.limits
        if isinstance(spec.default, int):
            d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
    return d


def create_node(**node_kwargs: Any) -> InferenceNode:
    """Build the node (rclpy must be initialised); raise AisraError on a bad start-up."""
    return InferenceNode(**node_kwargs)


# The longest the executor waits in C. Python runs our signal handlers only between waits, and
# with use_sim_time no timer wakes it while /clock stands still.
SPIN_WAKE_SECONDS = 0.25


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def make_executor(kind: str) -> Executor:
    """The executor the ``executor`` parameter names (``single`` or ``events``).

    ``events`` is rclpy's C++ ``rclpy.experimental.EventsExecutor`` (Jazzy's rclpy 7.1.4 on,
    Kilted); an rclpy without it (Humble's) is an AisraError, as any bad start-up.
    """
    if kind != "events":
        return SingleThreadedExecutor()
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        raise AisraError(
            "parameter executor 'events' needs rclpy.experimental.EventsExecutor "
            "(rclpy 7.1.4 on: ROS 2 Jazzy, Kilted); this rclpy has none: use executor 'single'"
        ) from None
    return EventsExecutor()


def _spin(executor: Executor) -> None:
    """``executor.spin()``, waking at least every :data:`SPIN_WAKE_SECONDS`.

    Both executors return from ``spin_once`` after the timeout with nothing to do, so Python
    runs our signal handlers (which raise KeyboardInterrupt here) within that time.
    """
    while rclpy.ok():
        executor.spin_once(timeout_sec=SPIN_WAKE_SECONDS)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM, then publish a zero velocity and exit 0.

    Exit 2 with one fatal log line on a bad start-up.
    """
    return run_node(create_node, argv)


def run_node(factory: Callable[[], InferenceNode], argv: Sequence[str] | None = None) -> int:
    """:func:`main` for the node ``factory`` makes (this one, or the lifecycle node's)."""
    args = list(sys.argv if argv is None else argv)
    if wants_help(args):
        print(help_text(), end="")
        return 0
    # Our own handlers (not rclpy's, which would shut the context down before we can say stop).
    rclpy.init(
        args=args,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    node: InferenceNode | None = None
    try:
        node = factory()
        executor = make_executor(node.settings.executor)
    except AisraError as e:
        rclpy.logging.get_logger(NODE_NAME).fatal(f"cannot start: {e}")
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        return 2
    executor.add_node(node)
    # Keep every object made so far (modules, the model, the node) out of the garbage
    # collector's later passes: they live as long as the process, and scanning them is what
    # makes the collector's occasional pauses long.
    gc.collect()
    gc.freeze()
    try:
        _spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        node.get_logger().info("stopping: publishing a zero velocity")
    finally:
        # Publishing needs no executor: the zero goes out from here whichever one spun.
        if rclpy.ok() and node.driving():
            node.publish_stop()
            node.cmd_pub.wait_for_all_acked(Duration(seconds=0.5))
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
