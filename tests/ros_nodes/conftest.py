"""Fixtures for the node's tests: a small model trained here, and the node's files."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import ros_nodes
from aisra.policy import OnnxPolicy

CONFIG_YAML = Path(ros_nodes.__file__).resolve().parent / "config" / "aisra.yaml"
SECTOR_MODEL = Path(__file__).resolve().parents[1] / "fixtures" / "sector_model"


@pytest.fixture(scope="session")
def config_yaml() -> Path:
    """The node's shipped parameter file."""
    return CONFIG_YAML


@pytest.fixture(scope="session")
def synthetic_model(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Path:
    """A model directory: ``training.nets.MLP`` trained for a few hundred Adam steps on
    synthetic scans whose class is the bearing of one obstacle (see ``tests.ros_nodes.synthetic``),
    exported with ``training.export.export_artifact``. Cached across test modules and runs."""
    pytest.importorskip("torch")
    from harness.models import cached_synthetic_model

    cache = getattr(request.config, "cache", None)
    root = Path(cache.mkdir("aisra-models")) if cache else tmp_path_factory.mktemp("models")
    return cached_synthetic_model(root)


@pytest.fixture(scope="session")
def synthetic_policy(synthetic_model: Path) -> OnnxPolicy:
    return OnnxPolicy(synthetic_model)


@pytest.fixture(scope="module")
def sector_node(config_yaml: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    """The node with its shipped parameters on the committed sector model
    (``tests/fixtures/sector_model``) and a 60 s watchdog, for a module whose ``node`` it is."""
    from harness.process import STAGES_ALONE, NodeProcess

    with NodeProcess(
        params_file=config_yaml,
        params={"model_dir": SECTOR_MODEL, "scan_timeout": 60.0, **STAGES_ALONE},
        log_dir=tmp_path_factory.mktemp("ros-log"),
    ) as n:
        yield n


@pytest.fixture(scope="module")
def client(node: Any) -> Iterator[Any]:
    """A connected :class:`harness.client.ScanClient` for the module's ``node`` fixture (a module
    whose node needs another client — stamped, remapped, with /clock — defines its own)."""
    from harness.client import ScanClient

    with ScanClient() as c:
        c.wait_connected()
        yield c
