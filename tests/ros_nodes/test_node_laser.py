"""The node checks the laser against the one the model was trained on, over real DDS on loopback.

A model trained on a 3.5 m LDS-01 (``model.json`` ``laser``) given a TurtleBot 4's 12 m scans:
the node says so at the first scan, in the log and in ``/diagnostics``, and reads the scans as
the training laser would have seen the world: returns beyond 3.5 m are its no-return. The model
is the torch-free sector model with such a record added to its ``model.json``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from aisra.policy import OnnxPolicy
from aisra.scan import preprocess_scan
from harness.sector_model import fixture_with
from harness.synthetic import canonical_geometry, class_ranges

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from harness.client import ScanClient  # noqa: E402
from harness.process import STAGES_ALONE, NodeProcess  # noqa: E402

LDS01 = canonical_geometry(360)  # what the model was trained on
TRAINED_REACH = LDS01.range_max
TB4 = replace(LDS01, range_max=12.0)  # the same beams, reaching 12 m
TIMEOUT = 10.0


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    laser = {
        "beams": 360,
        "field_of_view_deg": 360.0,
        "range_min": LDS01.range_min,
        "range_max": TRAINED_REACH,
    }
    return fixture_with(tmp_path_factory.mktemp("lds01") / "model", lambda m: m.update(laser=laser))


@pytest.fixture(scope="module")
def node(
    config_yaml: Path, model: Path, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[NodeProcess]:
    with NodeProcess(
        params_file=config_yaml,
        params={"model_dir": model, "scan_timeout": 60.0, **STAGES_ALONE},
        log_dir=tmp_path_factory.mktemp("ros-log"),
    ) as n:
        yield n


def far_scene() -> np.ndarray:
    """A forward scene with a wall at 8 m on the left, beyond the training laser's reach."""
    r = class_ranges("forward", LDS01, np.random.default_rng(5))
    r[60:120] = 8.0
    return r


def test_a_laser_that_reaches_further_is_read_as_the_training_laser(
    client: ScanClient, node: NodeProcess, model: Path
) -> None:
    far = far_scene()
    seen_short = far.copy()
    seen_short[60:120] = np.inf  # what the 3.5 m laser gives there: no return
    reply_far = client.request(far, TB4, timeout=TIMEOUT)
    reply_short = client.request(seen_short, LDS01, timeout=TIMEOUT)
    assert reply_far.prediction is not None and reply_short.prediction is not None
    p_far = reply_far.prediction.probabilities
    assert p_far == pytest.approx(reply_short.prediction.probabilities, abs=1e-6)
    # Not a test that cannot fail: read raw, the 8 m returns change what the model says, by
    # far more than the message's 6 decimals (the sector model is sure of "forward" either way).
    policy = OnnxPolicy(model)
    raw = preprocess_scan(far, TB4, beams=360, invalid_value=policy.meta.invalid_value)
    unmapped = dict(zip(policy.classes, policy.predict_proba(raw.ranges)[0], strict=True))
    assert max(abs(unmapped[c] - p_far[c]) for c in policy.classes) > 2e-5
    node.wait_for_line(
        r"the laser differs from the one the model was trained on: range_max 12 m where the "
        r"model was trained on 3\.5 m: returns beyond 3\.5 m are read as no-return",
        TIMEOUT,
    )


def test_diagnostics_carry_the_laser_warning_while_it_lasts(client: ScanClient) -> None:
    client.request(far_scene(), TB4, timeout=TIMEOUT)
    diag = client.wait_for_diagnostics(lambda d: bool(d["laser_warning"]), TIMEOUT, "warning")
    assert "range_max 12 m" in diag["laser_warning"]
    assert diag["level"] == "1" and diag["message"].startswith("laser differs")
    client.request(far_scene(), LDS01, timeout=TIMEOUT)  # the training laser again
    diag = client.wait_for_diagnostics(lambda d: d["scans"] != "0", TIMEOUT, "diagnostics")
    assert diag["laser_warning"] == ""
