"""The test harness's first contact over real DDS (harness.client.ScanClient.request): the first
scan after discovery can be lost (the node's best-effort subscription drops what comes before
it has discovered our publisher), so ``request`` sends it again until the node answers one.

Here the first scan goes out before the node even runs: only a scan sent again can be answered.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from harness.client import FIRST_CONTACT_RETRY, ScanClient  # noqa: E402
from harness.process import NodeProcess  # noqa: E402
from harness.synthetic import canonical_geometry, class_ranges  # noqa: E402

SECTOR_MODEL = Path(__file__).resolve().parents[1] / "fixtures" / "sector_model"
G360 = canonical_geometry(360)


def test_a_scan_sent_before_the_node_runs_is_answered_once_it_does(tmp_path: Path) -> None:
    node = NodeProcess(params={"model_dir": SECTOR_MODEL, "scan_timeout": 60.0}, log_dir=tmp_path)
    with ScanClient() as client:
        first = client.next_stamp()
        node.start()
        try:
            reply = client.request(
                class_ranges("forward", G360, np.random.default_rng(5)), G360, timeout=60.0
            )
            assert reply.command.linear == pytest.approx(0.15)  # the sector model's forward
            # the scan answered was sent again, at least one retry period after the first
            assert reply.stamp_ns > first + FIRST_CONTACT_RETRY * 1e9 * 0.9
            again = client.request(class_ranges("left", G360), G360, timeout=10.0)
            assert again.prediction is not None and again.prediction.class_name == "left"
        finally:
            node.stop()
