"""One check of ``invalid_value``: the scan preprocessing and model.json refuse the same values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aisra.artifact import ModelMeta
from aisra.errors import ModelError, ScanError
from aisra.scan import RANGE_MAX, ScanGeometry, check_invalid_value, preprocess_scan

BAD = [math.nan, math.inf, -math.inf, True, "5", "max", None, [1.0]]


@pytest.mark.parametrize("value", [RANGE_MAX, 0, 3.5, -1.0])
def test_accepted(value: object) -> None:
    checked = check_invalid_value(value)
    assert checked == value and (checked == RANGE_MAX or isinstance(checked, float))


@pytest.mark.parametrize("value", BAD)
def test_refused_everywhere_with_the_same_words(value: object) -> None:
    words = "invalid_value must be a finite number or 'range_max'"
    with pytest.raises(ScanError, match=words):
        check_invalid_value(value)
    geometry = ScanGeometry(0.0, math.pi / 2, 4, 0.1, 3.5)
    with pytest.raises(ScanError, match=words):
        preprocess_scan(np.ones(4), geometry, beams=4, invalid_value=value)  # type: ignore[arg-type]
    meta = ModelMeta(["forward", "left"], 4, value, {}, {"forward": [0.1, 0], "left": [0, 1]}, "")  # type: ignore[arg-type]
    with pytest.raises(ModelError, match=words):
        meta.validate("m/model.json")


def test_range_max_means_the_scans_range_max() -> None:
    geometry = ScanGeometry(0.0, math.pi / 2, 4, 0.1, 3.5)
    out = preprocess_scan([1.0, math.nan, 2.0, 0.0], geometry, beams=4)
    assert out.ranges.tolist() == [1.0, 3.5, 2.0, 3.5]
