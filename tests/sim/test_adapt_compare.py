"""sim.adapt_compare (``aisra-sim adapt-compare``): adapted against unadapted takeovers summed
over deployments × seeds with a paired bootstrap interval, per deployment with its own interval,
turning on the spot and the original world's autonomy; the goals; bad input."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from sim.adapt_compare import compare, conditions_of, goals
from sim.cli import main


def result(
    world: str,
    seed: int,
    adapted: int,
    unadapted: int,
    *,
    turn: tuple[float, float] = (10.0, 10.0),
    autonomy: tuple[float, float] = (90.0, 90.0),
    yaw: float = 0.0,
) -> dict[str, Any]:
    """An adapt.json as run_adapt writes it, reduced to what the comparison reads."""

    def score(t: float) -> dict[str, float]:
        return {"time_turning_in_place_s": t}

    return {
        "world": world,
        "teacher": "scripted",
        "laser_yaw_unknown_to_the_model": yaw,
        "seed": seed,
        "original_world_score_unadapted": {"autonomy_pct": autonomy[1]},
        "conditions": [
            {"condition": "no adaptation", "takeovers": unadapted, "score": score(turn[1])},
            {
                "condition": "adapt λ=1",
                "takeovers": adapted,
                "score": score(turn[0]),
                "original_world_score": {"autonomy_pct": autonomy[0]},
                "kept": 3,
                "undone": 1,
            },
        ],
    }


def test_the_paired_ratio_and_each_deployment_against_its_own_noise() -> None:
    runs = [
        result("a", 1, 2, 10, turn=(12.0, 10.0)),
        result("a", 2, 3, 9, turn=(11.0, 10.0)),
        result("a", 3, 1, 11, turn=(13.0, 10.0)),
        result("b", 1, 9, 4, autonomy=(86.0, 90.0)),  # consistently worse: beyond its noise
        result("b", 2, 8, 4, autonomy=(88.0, 90.0)),
        result("b", 3, 9, 5, autonomy=(87.0, 90.0)),
        result("c", 1, 5, 0, yaw=0.1),  # one bad seed, no others: within its noise
        result("c", 2, 0, 4, yaw=0.1),
        result("c", 3, 0, 3, yaw=0.1),
    ]
    c = compare(runs, "adapt λ=1")
    assert c["units"] == 9 and c["takeovers_adapted"] == 37 and c["takeovers_unadapted"] == 50
    r = c["takeovers_ratio"]
    assert r["mean"] == pytest.approx(37 / 50) and r["lo"] < r["mean"] < r["hi"]
    by = {d["deployment"]: d for d in c["deployments"]}
    assert set(by) == {
        "a, scripted teacher",
        "b, scripted teacher",
        "c, scripted teacher, laser turned 0.1 rad",
    }
    a, b = by["a, scripted teacher"], by["b, scripted teacher"]
    assert a["difference"]["mean_diff"] == pytest.approx(-8.0) and not a["worse_beyond_noise"]
    assert b["difference"]["lo"] > 0 and b["worse_beyond_noise"]
    assert not by["c, scripted teacher, laser turned 0.1 rad"]["worse_beyond_noise"]
    assert c["turning_ratio"]["mean"] == pytest.approx(96 / 90)
    assert c["original_autonomy_difference"]["mean"] == pytest.approx(-9 / 9)
    assert c["kept"] == 27 and c["undone"] == 9
    met = goals(c)
    assert met["takeovers_at_most_0.6x"] is False  # 0.74
    assert met["no_deployment_worse_beyond_noise"] is False  # b
    assert met["original_autonomy_within_2_points"] is True
    assert met["turning_at_most_1.5x"] is True
    assert conditions_of(runs) == ["adapt λ=1"]


def test_the_goals_are_met_or_not_measurable() -> None:
    runs = [result("a", s, 1, 10) for s in (1, 2, 3)] + [result("b", s, 2, 8) for s in (1, 2)]
    met = goals(compare(runs, "adapt λ=1"))
    assert all(met.values())
    none = goals(compare([result("a", 1, 0, 0), result("a", 2, 0, 0)], "adapt λ=1"))
    assert none["takeovers_at_most_0.6x"] is None and none["paired_interval_below_1"] is None
    with pytest.raises(ValueError, match="appear twice"):
        compare([result("a", 1, 0, 1), result("a", 1, 2, 1)], "adapt λ=1")
    with pytest.raises(ValueError, match="no result has both"):
        compare([result("a", 1, 0, 1)], "adapt λ=0.99")


def test_the_command_prints_the_tables_writes_json_and_refuses_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    paths = []
    for i, (a, u) in enumerate([(1, 6), (2, 5), (0, 4)]):
        p = tmp_path / f"r{i}" / "adapt.json"
        p.parent.mkdir()
        p.write_text(json.dumps(result("house", i, a, u)), encoding="utf-8")
        paths.append(str(p))
    out = tmp_path / "compare.json"
    assert main(["adapt-compare", *paths, "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "takeovers 3 adapted / 15 unadapted = 0.20" in text
    assert "| house, scripted teacher | 3 | 3 | 15 |" in text
    data = json.loads(out.read_text())
    assert data["compared"][0]["goals"]["takeovers_at_most_0.6x"] is True
    assert main(["adapt-compare", paths[0], paths[0]]) == 2  # the same unit twice
    assert main(["adapt-compare", paths[0], "--condition", "adapt λ=0.5"]) == 2
    bad = tmp_path / "bad.json"
    bad.write_text('{"model": "x"}', encoding="utf-8")
    assert main(["adapt-compare", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.json" in err and "no conditions" in err
