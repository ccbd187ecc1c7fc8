"""studies/masked_accuracy.py: the near-ahead rows and the figures, on hand-made rows."""

from __future__ import annotations

import numpy as np
import pytest

from studies.masked_accuracy import masked_figures, near_ahead


def test_near_ahead_by_hand() -> None:
    x = np.full((4, 36), 3.0)  # beam i at 10·i degrees
    x[0, 0] = 0.3  # straight ahead
    x[1, 33] = 0.4  # 330°: within ±30°
    x[2, 4] = 0.3  # 40°: outside
    x[3, 0] = 0.0  # no return, not an obstacle
    assert near_ahead(x).tolist() == [True, True, False, False]


def test_masked_figures_with_a_predictor_that_reads_the_front() -> None:
    # predicts 0 (forward) unless the beam straight ahead is nearer than 1 m (then 1)
    def predict(rows: np.ndarray) -> np.ndarray:
        return np.where(rows[:, 0] < 1.0, 1, 0)

    x = np.full((10, 36), 3.0)
    x[:4, 0] = 0.3  # four scans with an obstacle ahead
    y = np.where(x[:, 0] < 1.0, 1, 0)
    masks = np.zeros((10, 36), dtype=bool)
    masks[:2, 0] = True  # two of them lose the return ahead: read as range_max (3.5)
    f = masked_figures(predict, x, y, masks, fill=3.5, forward=0)
    assert f["accuracy_clean"] == 1.0 and f["accuracy_masked"] == pytest.approx(0.8)
    assert f["changed"] == pytest.approx(0.2) and f["near_ahead_rows"] == 4
    assert f["near_forward_clean"] == 0.0 and f["near_forward_masked"] == pytest.approx(0.5)
    assert f["invalid_share"] == pytest.approx(2 / 360)
