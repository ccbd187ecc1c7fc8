"""Fixtures for the data_tools tests."""

from __future__ import annotations

import pytest

from data_tools.bagwrite import BAG_FORMATS
from tests.data_tools.bags import BAG_NAMES, DriveBag, write_drive_bag


@pytest.fixture(params=BAG_FORMATS)
def bag_format(request) -> str:
    return request.param


@pytest.fixture
def drive_bag(tmp_path, bag_format) -> DriveBag:
    return write_drive_bag(tmp_path / BAG_NAMES[bag_format], bag_format)
