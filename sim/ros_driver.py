"""The closed loop through the deployed path: ``aisra-node`` in its own process, over DDS.

The simulator publishes each scan as a sensor_msgs/LaserScan and drives with the Twist the node
answers on ``cmd_vel``. The node runs with a private ``ROS_DOMAIN_ID`` and localhost discovery
(:mod:`harness.process`), and with ``use_sim_time``: before each scan the simulator publishes
the simulated time on ``/clock`` and stamps the scan with it, so the node's watchdog runs in
simulated time (it holds while the simulator waits for an answer, however long that takes on the
wall clock). Simulated time waits for each answer, so the score is the node's own, whatever the
DDS latency. The node's parameters are the settings' changed ones
(:meth:`aisra.settings.Settings.changed`) over the node's defaults.
Importing this module needs rclpy.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from aisra.errors import AisraError
from aisra.scan import ScanGeometry
from sim.driver import Command
from sim.laser import LaserConfig

if TYPE_CHECKING:
    from aisra.settings import Settings


def sim_node_params(model_dir: Path | str, settings: Settings | None) -> dict[str, object]:
    """The node's parameters for ``model_dir``, ``settings`` and simulated time."""
    return {
        **(settings.changed() if settings is not None else {}),
        "model_dir": str(Path(model_dir).resolve()),
        "intra_op_threads": 1,
        "use_sim_time": True,
    }


class RosNodeDriver:
    """A driver whose every decision is the real node's answer to the scan, over DDS.

    It keeps the simulated time itself: scan ``k`` (counted over the driver's life, across
    episodes and interventions) is at ``(k + 1) * scan_period`` s, the simulator's laser
    period by default.
    """

    name = "model (ros)"

    def __init__(
        self,
        model_dir: Path | str,
        settings: Settings | None = None,
        domain_id: int | None = None,
        timeout: float = 10.0,
        scan_period: float | None = None,
    ) -> None:
        try:
            from harness.client import ScanClient
            from harness.process import NodeProcess
        except ImportError as e:
            raise AisraError(f"--ros needs ROS 2 (rclpy) in this Python: {e}") from None
        self.timeout = timeout
        self.scan_period_ns = round(
            1e9 * (LaserConfig().period if scan_period is None else scan_period)
        )
        self._logs = tempfile.TemporaryDirectory(prefix="aisra-sim-ros-")
        self.node = NodeProcess(
            params=sim_node_params(model_dir, settings),
            domain_id=domain_id,
            log_dir=self._logs.name,
        )
        self.client: ScanClient | None = None
        try:
            self.node.__enter__()
            self.client = ScanClient(domain_id=self.node.domain_id, name="aisra_sim", clock=True)
            self.client.wait_connected()
        except Exception as e:
            self.close()
            raise AisraError(f"the ROS node did not come up: {str(e).splitlines()[0]}") from None
        self.scans = 0

    def reset(self) -> None:
        pass  # the node keeps its own vote window; an intervention does not restart it

    def decide(self, ranges: npt.NDArray[np.float32], geometry: ScanGeometry) -> Command:
        assert self.client is not None
        now = (self.scans + 1) * self.scan_period_ns
        self.client.publish_clock(now)
        reply = self.client.request(ranges, geometry, stamp_ns=now, timeout=self.timeout)
        self.client.clear()  # keep the collected messages short: one scan in flight at a time
        self.scans += 1
        pred = reply.prediction
        name = "" if pred is None else pred.class_name or pred.reason
        if pred is not None and pred.class_name and pred.reason:
            name = f"{pred.class_name}/{pred.reason}"
        return Command(name or "?", reply.command.linear, reply.command.angular)

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        self.node.stop()
        self._logs.cleanup()

    def __enter__(self) -> RosNodeDriver:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
