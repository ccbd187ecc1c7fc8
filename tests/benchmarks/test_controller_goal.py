"""aisra-bench's cost goal for the whole decision path (issue 23 item 5): Controller.step's
median against the bare policy step's, from one interleaved run, printed side by side."""

from __future__ import annotations

import pytest

from benchmarks.latency.report import controller_goal, controller_line, goals


def cases(controller: float, pipeline: float) -> dict[str, dict[str, float]]:
    return {
        "controller_step": {"p50_us": controller, "p99_us": 2 * controller},
        "pipeline_ort_1t": {"p50_us": pipeline, "p99_us": 2 * pipeline},
    }


def test_the_goal_is_the_ratio_of_the_two_medians() -> None:
    g = controller_goal(cases(51.0, 34.0))
    assert g["measured_ratio"] == pytest.approx(1.5) and g["met"] is True  # on the goal: met
    assert (g["controller_p50_us"], g["pipeline_p50_us"]) == (51.0, 34.0)
    assert controller_goal(cases(52.0, 34.0))["met"] is False
    assert controller_goal({"pipeline_ort_1t": {"p50_us": 34.0}}) == {
        "measured_ratio": None,
        "met": None,
    }
    assert goals({"cases": cases(60.0, 40.0)}, None)["controller_step_p50_le_1.5x_pipeline"][
        "measured_ratio"
    ] == pytest.approx(1.5)


def test_the_line_shows_both_figures_and_the_ratio() -> None:
    line = controller_line(cases(68.0, 34.0))
    assert line == (
        "controller_step p50 68.0 µs vs pipeline_ort_1t p50 34.0 µs: 2.00× (goal ≤ 1.5×, NOT met)"
    )
    assert controller_line({}) is None
