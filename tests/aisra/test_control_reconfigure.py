"""Controller.reconfigure: the node's run-time parameters, swapped in between two scans."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from aisra.control import STOP_ZONE, Controller
from aisra.errors import AisraError
from aisra.policy import OnnxPolicy
from aisra.settings import Settings

fixtures = pytest.importorskip("harness.synthetic")
G360 = fixtures.canonical_geometry(360)


@pytest.fixture(scope="module")
def policy(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> OnnxPolicy:
    cache = getattr(request.config, "cache", None)
    root = Path(cache.mkdir("aisra-models")) if cache else tmp_path_factory.mktemp("models")
    from harness.models import cached_synthetic_model

    return OnnxPolicy(cached_synthetic_model(root))


def scan(name: str) -> np.ndarray:
    return fixtures.class_ranges(name, G360, np.random.default_rng(1))


def test_a_wider_stop_sector_is_used_at_once(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(clearance_distance=0.0))  # the stop zone alone
    r = scan("forward")
    r[315] = 0.15  # 45° to the right
    assert c.step(r, G360).reason == ""  # the default ±30° sector, now cached for G360
    c.reconfigure(Settings(stop_half_angle=math.radians(50), clearance_distance=0.0))
    d = c.step(r, G360)
    assert (d.reason, d.linear) == (STOP_ZONE, 0.0)


def test_new_smoothing_starts_a_new_window(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(smoothing=5))
    for _ in range(4):
        c.step(scan("forward"), G360)
    c.reconfigure(Settings(smoothing=2))
    assert c.step(scan("left"), G360).class_name == "left"  # the forwards are forgotten
    assert c.step(scan("forward"), G360).class_name == "forward"  # tie: the newest
    assert c.step(scan("left"), G360).class_name == "left"


def test_velocities_and_scales_are_rebuilt(policy: OnnxPolicy) -> None:
    c = Controller(policy)
    c.reconfigure(Settings(linear_scale=0.5, velocities={"left": (0.1, 0.8)}))
    d = c.step(scan("left"), G360)
    assert (d.linear, d.angular) == (0.05, 0.8)
    assert c.stats.scans == 1


def test_a_bad_config_changes_nothing(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(smoothing=3))
    before = (c.settings, c.table.copy())
    with pytest.raises(AisraError, match="min_confidence"):
        c.reconfigure(Settings(smoothing=1, min_confidence=2.0))
    assert c.settings == before[0]
    np.testing.assert_array_equal(c.table, before[1])
