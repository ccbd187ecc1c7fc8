"""The safety layer's model: the committed hand-weighted fixture (numpy + onnxruntime only)."""

from __future__ import annotations

from pathlib import Path

import pytest

from aisra.policy import OnnxPolicy

# Written by harness/sector_model.py; tests/aisra/test_policy.py checks it is regenerated as is.
SECTOR_MODEL = Path(__file__).resolve().parents[1] / "fixtures" / "sector_model"


@pytest.fixture(scope="session")
def sector_model() -> Path:
    return SECTOR_MODEL


@pytest.fixture(scope="session")
def policy(sector_model: Path) -> OnnxPolicy:
    return OnnxPolicy(sector_model)
