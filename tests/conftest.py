"""Fixtures shared by the whole suite."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
REAL_DATA = REPO.parent / "shared" / "data" / "real"


@pytest.fixture
def real_bag():
    """Path of a recording in ../shared/data/real/, or a clean skip where it is absent."""

    def get(name: str) -> Path:
        path = REAL_DATA / name
        if not path.exists():
            pytest.skip(f"real recording {name} not found in {REAL_DATA} (no ../shared here)")
        return path

    return get
