"""Test and benchmark plumbing: run ``aisra-node`` in its own process and talk to it over DDS.

- :class:`NodeProcess` starts the node as a subprocess with parameters, a params file and remaps
  in a private ROS environment (:func:`ros_environment`: its own ``ROS_DOMAIN_ID``, discovery on
  localhost), waits until it logs that it is ready, and stops it (SIGINT, then harder).
- :class:`ScanClient` is a small rclpy node in the calling process: it publishes LaserScans
  (ranges + :class:`~aisra.scan.ScanGeometry` + stamp) and collects what the node publishes on
  ``cmd_vel`` (Twist or TwistStamped), ``~/prediction`` and ``/diagnostics``.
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

Importing this module needs rclpy.
"""

from __future__ import annotations

import array
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import weakref
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from rcl_interfaces.srv import GetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import LaserScan
from std_srvs.srv import SetBool

from aisra.scan import ScanGeometry
from ros_nodes.aisra_node import DIAGNOSTIC_NAME, NODE_NAME, READY_MESSAGE
from ros_nodes.prediction import PREDICTION_NAME, Prediction, read_prediction

T = TypeVar("T")
NODE = f"/{NODE_NAME}"


class NodeExited(RuntimeError):
    """The node process ended while we waited for it; ``output`` is what it printed."""

    def __init__(self, returncode: int, output: str) -> None:
        super().__init__(f"aisra-node exited with status {returncode}:\n{output}")
        self.returncode = returncode
        self.output = output


def default_domain_id() -> int:
    """A ROS_DOMAIN_ID in 1..100 derived from this process's pid."""
    return 1 + os.getpid() % 100


def ros_environment(
    domain_id: int | None = None, base: Mapping[str, str] | None = None
) -> dict[str, str]:
    """``base`` (default ``os.environ``) with a private ROS domain and localhost discovery."""
    env = dict(os.environ if base is None else base)
    env.update(
        ROS_DOMAIN_ID=str(default_domain_id() if domain_id is None else domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        RCUTILS_LOGGING_BUFFERED_STREAM="0",
        RCUTILS_COLORIZED_OUTPUT="0",
        PYTHONUNBUFFERED="1",
    )
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it
    env.pop("ROS_STATIC_PEERS", None)
    return env


def param_arg(name: str, value: Any) -> str:
    """``name:=value`` for ``--ros-args -p`` (values in YAML syntax; JSON is YAML)."""
    if isinstance(value, Path):
        value = str(value)
    if isinstance(value, tuple):
        value = list(value)
    return f"{name}:={json.dumps(value)}"


def _kill(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)  # a clean exit frees its DDS shared memory
        try:
            proc.wait(2.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


class NodeProcess:
    """``aisra-node`` in a subprocess. Use as a context manager, or call start/stop.

    ``params`` become ``-p name:=value``, ``params_file`` ``--params-file``, ``remaps``
    (``{"scan": "base_scan"}``) ``-r from:=to``. The command defaults to this Python running
    ``-m ros_nodes.aisra_node``. Output (stdout and stderr together) is collected in ``lines``.
    """

    def __init__(
        self,
        *,
        params: Mapping[str, Any] | None = None,
        params_file: Path | str | None = None,
        remaps: Mapping[str, str] | None = None,
        domain_id: int | None = None,
        ros_args: Sequence[str] = (),
        command: Sequence[str] | None = None,
        env: Mapping[str, str] | None = None,
        log_dir: Path | str | None = None,
    ) -> None:
        self.domain_id = default_domain_id() if domain_id is None else domain_id
        self.command = list(command or [sys.executable, "-m", "ros_nodes.aisra_node"])
        args = ["--ros-args"]
        if params_file is not None:
            args += ["--params-file", str(params_file)]
        for name, value in (params or {}).items():
            args += ["-p", param_arg(name, value)]
        for src, dst in (remaps or {}).items():
            args += ["-r", f"{src}:={dst}"]
        self.args = [*args, *ros_args]
        self.env = ros_environment(self.domain_id, env)
        if log_dir is not None:
            self.env["ROS_LOG_DIR"] = str(log_dir)
        self.lines: list[str] = []
        self.proc: subprocess.Popen[str] | None = None
        self._cond = threading.Condition()
        self._reader: threading.Thread | None = None

    @property
    def output(self) -> str:
        with self._cond:
            return "\n".join(self.lines)

    @property
    def returncode(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    def start(self) -> NodeProcess:
        self.proc = subprocess.Popen(
            [*self.command, *self.args],
            env=self.env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
        )
        # Should the caller forget stop() (or die), the node still goes when this object does.
        weakref.finalize(self, _kill, self.proc)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        return self

    def _read(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._cond:
                self.lines.append(line.rstrip("\n"))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    def wait_for_line(self, pattern: str, timeout: float = 30.0, start: int = 0) -> str:
        """The first output line from index ``start`` on matching regex ``pattern``.

        Raises :class:`NodeExited` if the process ends first, TimeoutError after ``timeout``.
        """
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        seen = start
        with self._cond:
            while True:
                for line in self.lines[seen:]:
                    if rx.search(line):
                        return line
                seen = len(self.lines)
                if (
                    self.proc is not None
                    and self.proc.poll() is not None
                    and not (self._reader and self._reader.is_alive())
                ):
                    raise NodeExited(self.proc.returncode, "\n".join(self.lines))
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"no line matching {pattern!r}:\n" + "\n".join(self.lines))
                self._cond.wait(min(left, 0.2))

    def count_lines(self, pattern: str, start: int = 0, end: int | None = None) -> int:
        """How many output lines in ``lines[start:end]`` match regex ``pattern``."""
        rx = re.compile(pattern)
        with self._cond:
            return sum(1 for line in self.lines[start:end] if rx.search(line))

    def wait_ready(self, timeout: float = 30.0) -> str:
        """Wait for the start-up line; return it."""
        return self.wait_for_line(re.escape(READY_MESSAGE), timeout)

    def wait_exit(self, timeout: float = 30.0) -> int:
        """Wait for the process to end by itself; return its status."""
        assert self.proc is not None
        code = self.proc.wait(timeout)
        if self._reader is not None:
            self._reader.join(timeout)
        return code

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT (a clean shutdown), then SIGTERM, then SIGKILL; return the status."""
        if self.proc is None:
            return 0
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                continue
        code = self.proc.wait()
        if self._reader is not None:
            self._reader.join(timeout)
        return code

    def __enter__(self) -> NodeProcess:
        self.start()
        try:
            self.wait_ready()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()


@dataclass(frozen=True)
class Command:
    """One message on ``cmd_vel``; ``stamp_ns`` is None for a plain Twist."""

    linear: float
    angular: float
    stamp_ns: int | None
    received_ns: int


@dataclass(frozen=True)
class Reply:
    """The answer to one scan: the command, its prediction (if collected) and the latency."""

    stamp_ns: int
    sent_ns: int
    command: Command
    prediction: Prediction | None

    @property
    def latency_ns(self) -> int:
        return self.command.received_ns - self.sent_ns


def stamp_to_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def scan_msg(
    ranges: npt.ArrayLike,
    geometry: ScanGeometry,
    stamp_ns: int,
    frame_id: str = "base_scan",
    scan_time: float = 0.2,
) -> LaserScan:
    """A sensor_msgs/LaserScan with ``ranges`` laid out as ``geometry`` says."""
    msg = LaserScan()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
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
    after its remaps. The client sets this process's ``ROS_DOMAIN_ID`` and
    ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (rmw reads them from the environment).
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
        self.commands: list[Command] = []  # in arrival order
        self.stamped_commands: dict[int, Command] = {}  # TwistStamped by stamp (the first)
        self.predictions: dict[int, Prediction] = {}
        self.diagnostics: list[dict[str, str]] = []
        self._last_stamp = 0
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

    # -- callbacks -------------------------------------------------------------------------

    def _on_cmd(self, msg: Twist | TwistStamped) -> None:
        now = time.perf_counter_ns()
        if isinstance(msg, TwistStamped):
            twist, stamp = msg.twist, stamp_to_ns(msg.header.stamp)
        else:
            twist, stamp = msg, None
        cmd = Command(twist.linear.x, twist.angular.z, stamp, now)
        self.commands.append(cmd)
        if stamp is not None:
            self.stamped_commands.setdefault(stamp, cmd)

    def _on_prediction(self, msg: DiagnosticArray) -> None:
        if msg.status and msg.status[0].name == PREDICTION_NAME:
            p = read_prediction(msg)
            self.predictions[p.stamp_ns] = p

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

    def wait_connected(self, timeout: float = 20.0) -> None:
        """Until the node subscribes to our scans and we hear its cmd_vel and prediction."""

        def connected() -> bool | None:
            ok = (
                self.scan_pub.get_subscription_count() > 0
                and self.cmd_sub.get_publisher_count() > 0
                and self.prediction_sub.get_publisher_count() > 0
            )
            return True if ok else None

        self.wait_for(connected, timeout, "the node's topics")

    # -- talking to the node ---------------------------------------------------------------

    def next_stamp(self) -> int:
        """A stamp (ns, wall clock) later than every stamp this client sent."""
        self._last_stamp = max(time.time_ns(), self._last_stamp + 1)
        return self._last_stamp

    def publish_scan(
        self, ranges: npt.ArrayLike, geometry: ScanGeometry, stamp_ns: int | None = None
    ) -> tuple[int, int]:
        """Publish one scan; return ``(stamp_ns, sent_ns)`` (sent: perf_counter_ns)."""
        stamp = self.next_stamp() if stamp_ns is None else int(stamp_ns)
        self._last_stamp = max(self._last_stamp, stamp)
        msg = scan_msg(ranges, geometry, stamp)
        sent = time.perf_counter_ns()
        self.scan_pub.publish(msg)
        return stamp, sent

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
    ) -> Reply:
        """Publish one scan and wait for the command that answers it."""
        stamp, sent = self.publish_scan(ranges, geometry, stamp_ns)
        return self.command_for(stamp, sent, timeout)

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

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> ScanClient:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


__all__ = [
    "Command",
    "NodeExited",
    "NodeProcess",
    "Reply",
    "ScanClient",
    "default_domain_id",
    "ros_environment",
    "scan_msg",
]
