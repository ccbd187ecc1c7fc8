"""Start ``aisra-node`` in its own process, in a private ROS environment (no rclpy at import).

:class:`NodeProcess` starts the node as a subprocess with parameters, a params file and remaps
in a private ROS environment (:func:`ros_environment`: its own ``ROS_DOMAIN_ID``, discovery on
localhost), waits until it logs that it is ready, and stops it (SIGINT, then harder). Talking to
the node over DDS is :mod:`harness.client`'s part, which needs rclpy.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import weakref
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ros_nodes.interface import READY_MESSAGE

# Set (``single`` or ``events``), every node started here gets ``-p executor:=<it>`` unless its
# params name one: the node's DDS tests then run on that rclpy executor.
EXECUTOR_ENV = "AISRA_NODE_EXECUTOR"
# Node parameters that turn off the clearance sweep, turn hold and recovery (all on by default),
# for a test about another stage (the class velocities, the stop zone, the mounting, the vote),
# which then sees that stage alone.
STAGES_ALONE: dict[str, Any] = {"clearance_distance": 0.0, "turn_hold": 0, "recovery_scans": 0}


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
    (``{"scan": "base_scan"}``) ``-r from:=to``; ``$AISRA_NODE_EXECUTOR`` is the default of the
    ``executor`` parameter. The command defaults to this Python running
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
        given = dict(params or {})
        if EXECUTOR_ENV in os.environ and "executor" not in given:
            given["executor"] = os.environ[EXECUTOR_ENV]
        for name, value in given.items():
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


__all__ = [
    "EXECUTOR_ENV",
    "NodeExited",
    "NodeProcess",
    "default_domain_id",
    "param_arg",
    "ros_environment",
]
