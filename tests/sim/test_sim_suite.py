"""``aisra-sim suite``: the default suite, the suite file's errors, determinism, the verdict, and
the same numbers on a two-worker Dask LocalCluster as locally."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from sim.cli import main
from sim.demo import DEFAULT_DAGGER_WORLDS, DEFAULT_TRAIN_WORLDS
from sim.suite import (
    DriverSpec,
    Suite,
    SuiteWorld,
    build_worlds,
    default_suite,
    driver_specs,
    load_suite,
    run_suite,
)
from sim.suite_report import compare, headline
from sim.world import get_world

SECTOR_MODEL = Path(__file__).resolve().parents[1] / "fixtures" / "sector_model"
REFS = [DriverSpec("scripted", "scripted"), DriverSpec("baseline", "baseline")]


def tiny_suite(runs: int = 2) -> Suite:
    return Suite(
        "tiny",
        (SuiteWorld("gen:clutter:easy:1", "easy"), SuiteWorld("gen:rooms:hard:1", "hard", 2)),
        runs=runs,
        minutes=0.25,
        seed=7,
    )


def numbers(report: dict) -> list[tuple]:
    """Everything but wall-clock times."""
    return [
        (r["world"], r["run"], r["seed"], r["driver"], json.dumps(r["metrics"]), str(r["events"]))
        for r in report["runs"]
    ]


def test_the_default_suite_is_fixed_graded_and_unseen_by_the_demo() -> None:
    suite = default_suite()
    specs = [w.spec for w in suite.worlds]
    assert len(specs) >= 20 and len(set(specs)) == len(specs)
    levels = {lv: sum(w.level == lv for w in suite.worlds) for lv in ("easy", "medium", "hard")}
    assert min(levels.values()) >= 7
    assert not set(specs) & (set(DEFAULT_TRAIN_WORLDS) | set(DEFAULT_DAGGER_WORLDS))
    assert sum(w.walkers > 0 for w in suite.worlds) >= 5
    worlds = build_worlds(suite)  # every one loads, has start poses and room for its walkers
    assert max(max(w.size) for w in worlds) >= 20.0  # a hall larger than the laser's range
    # the same grid for the same name (a fixed generator stream per name)
    a = get_world("gen:maze:hard:2").occupied
    b = get_world("gen:maze:hard:2").occupied
    assert hashlib.sha256(a.tobytes()).hexdigest() == hashlib.sha256(b.tobytes()).hexdigest()
    other = get_world("gen:maze:hard:1").occupied
    assert other.shape != a.shape or not np.array_equal(other, a)  # another seed, another maze


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("worlds: [corridor, nowhere]\n", "unknown world 'nowhere'"),
        ("worlds: [missing.yaml]\n", "cannot read the map"),
        ("worlds: [bad.yaml]\n", "map YAML lacks"),
        ("runs: 0\nworlds: [corridor]\n", "runs must be an integer ≥ 1"),
        ("minutes: -2\nworlds: [corridor]\n", "minutes must be a positive number"),
        ("minutes: .nan\nworlds: [corridor]\n", "minutes must be a positive number"),
        ("worlds:\n  - {world: corridor, walkers: -1}\n", "walkers must be an integer ≥ 0"),
        ("worlds:\n  - {world: corridor, speed: 3}\n", "unknown key(s) speed"),
        ("rounds: 3\nworlds: [corridor]\n", "unknown key(s) rounds"),
        ("worlds: []\n", "'worlds' must be a non-empty list"),
        ("worlds: [gen:maze:extreme:1]\n", "unknown difficulty 'extreme'"),
        ("[1, 2\n", "not valid YAML"),
    ],
)
def test_suite_file_errors_are_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, problem: str
) -> None:
    (tmp_path / "bad.yaml").write_text("image: x.pgm\n")  # a map YAML without resolution
    suite = tmp_path / "suite.yaml"
    suite.write_text(text)
    out = tmp_path / "out"
    assert main(["suite", "--suite", str(suite), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("aisra-sim: error: ") and problem in err[0]
    assert str(suite) in err[0]
    assert not out.exists()


def test_command_line_errors_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for argv, problem in (
        (["--model", str(tmp_path)], "no model.onnx"),
        (["--drivers", "scripted,teleport"], "unknown driver 'teleport'"),
        (["--suite", str(tmp_path / "none.yaml")], "no such suite file"),
        (["--levels", "impossible"], "unknown level"),
    ):
        assert main(["suite", *argv, "-o", str(tmp_path / "o"), "--quiet"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and problem in err[0], err


def test_a_suite_file_loads_worlds_levels_and_maps(tmp_path: Path) -> None:
    from sim.world import save_map_yaml

    save_map_yaml(get_world("gen:clutter:easy:2"), tmp_path / "maps" / "mine.yaml")
    (tmp_path / "suite.yaml").write_text(
        "name: mine\nruns: 2\nminutes: 0.5\nseed: 3\nworlds:\n"
        "  - corridor\n  - {world: gen:hall:hard:1, walkers: 2}\n"
        "  - {world: maps/mine.yaml, level: hard}\n"
    )
    s = load_suite(tmp_path / "suite.yaml")
    assert (s.name, s.runs, s.minutes, s.seed) == ("mine", 2, 0.5, 3)
    assert [(w.level, w.walkers) for w in s.worlds] == [("custom", 0), ("hard", 2), ("hard", 0)]
    assert Path(s.worlds[2].spec).is_absolute()


def test_a_fixed_seed_gives_the_same_suite_and_shared_starts() -> None:
    a = run_suite(tiny_suite(), REFS, jobs=1)
    b = run_suite(tiny_suite(), REFS, jobs=2)  # and the same on two local processes
    assert numbers(a) == numbers(b)
    # every driver drove the same starts: same seeds, and the same first pose
    seeds = {(r["world"], r["run"]): set() for r in a["runs"]}
    for r in a["runs"]:
        seeds[(r["world"], r["run"])].add(r["seed"])
    assert all(len(v) == 1 for v in seeds.values())
    traj = a["_trajectories"]
    for i in range(2):
        np.testing.assert_array_equal(traj[(i, "scripted")][0][0], traj[(i, "baseline")][0][0])
    assert a["worlds"][1]["walkers"] == 2 and a["worlds"][0]["run_seeds"] == [7, 8]


def test_the_same_numbers_on_a_two_worker_dask_cluster() -> None:
    pytest.importorskip("distributed")
    local = run_suite(tiny_suite(runs=1), REFS, jobs=1)
    dask = run_suite(tiny_suite(runs=1), REFS, jobs=2, scheduler="local")
    assert dask["timing"]["backend"].startswith("dask") and "2 worker" in dask["timing"]["backend"]
    assert numbers(dask) == numbers(local)


def _runs(values: dict[str, list[float]], interventions: dict[str, list[int]]) -> list[dict]:
    runs = []
    for name, covs in values.items():
        for k, cov in enumerate(covs):
            m = {
                "coverage_pct": cov,
                "interventions": interventions[name][k],
                "success": int(interventions[name][k] == 0),
                "collisions": interventions[name][k],
                "autonomy_pct": 100.0,
                "distance_m": 40.0,
                "time_stopped_s": 0.0,
                "time_turning_in_place_s": 10.0,
            }
            runs.append({"world_index": k // 4, "run": k % 4, "driver": name, "metrics": m})
    return runs


def test_the_verdict_on_a_constructed_case() -> None:
    """The model covers 6 points more than the baseline on every start (starts differ by tens
    of points) with as many interventions; its teacher covers 10 more than the baseline."""
    rng = np.random.default_rng(1)
    base = list(rng.uniform(10, 60, size=12))
    values = {
        "model": [b + 6 + rng.normal(0, 0.5) for b in base],
        "scripted": [b + 10 for b in base],
        "baseline": base,
    }
    iv = {n: [k % 2 for k in range(12)] for n in values}
    drivers = [DriverSpec("model", "model"), *[DriverSpec(n, n) for n in ("scripted", "baseline")]]
    comps = compare(_runs(values, iv), [d.name for d in drivers])
    cov = next(
        c for c in comps if (c["a"], c["b"], c["metric"]) == ("model", "baseline", "coverage_pct")
    )
    assert cov["better"] == "model" and cov["lo"] < 6 < cov["hi"]
    ivs = next(
        c for c in comps if (c["a"], c["b"], c["metric"]) == ("model", "baseline", "interventions")
    )
    assert ivs["better"] is None and ivs["mean_diff"] == 0
    sc = next(
        c for c in comps if (c["a"], c["b"], c["metric"]) == ("model", "scripted", "coverage_pct")
    )
    assert sc["better"] == "scripted"
    overall = {
        n: {
            "coverage_pct": {"mean": float(np.mean(v))},
            "interventions": {"mean": float(np.mean(iv[n]))},
        }
        for n, v in values.items()
    }
    lines = headline(overall, comps, drivers)
    assert lines[0].startswith("model beats the baseline on coverage at no more interventions")
    share = 100 * np.mean(values["model"]) / np.mean(values["scripted"])
    assert f"model reaches {share:.0f} % of the scripted teacher's coverage" in lines[1]
    # with more interventions than the baseline, it does not beat it
    iv2 = dict(iv, model=[1] * 12)
    comps2 = compare(_runs(values, iv2), [d.name for d in drivers])
    assert headline(overall, comps2, drivers)[0].startswith(
        "model does not beat the baseline on coverage at no more interventions (more interventions)"
    )


def test_suite_command_writes_its_outputs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    argv = ["suite", "--model", str(SECTOR_MODEL), "--worlds", "gen:clutter:easy:1,corridor"]
    argv += ["--runs", "2", "--minutes", "0.2", "--jobs", "1", "-o", str(out), "--quiet"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "verdict: model" in printed and "coverage (%)" in printed
    report = json.loads((out / "suite.json").read_text())
    assert [d["name"] for d in report["drivers"]] == ["model", "scripted", "explorer", "baseline"]
    assert len(report["runs"]) == 2 * 2 * 4
    assert report["worlds"][0]["spec"] == "gen:clutter:easy:1"
    assert report["worlds"][1]["run_seeds"] == [1100, 1101]
    assert {"numpy", "python"} <= set(report["versions"])
    pairs = {(c["a"], c["b"]) for c in report["comparisons"]}
    assert ("model", "baseline") in pairs and len(pairs) == 6
    assert (
        "success" in report["overall"]["model"]
        and "coverage_pct" in report["per_world"]["corridor"]["baseline"]
    )
    md = (out / "suite.md").read_text()
    assert "## Paired comparisons" in md and "model" in md
    for png in ("suite_bars.png", "suite_trajectories.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_several_models_get_distinct_names(tmp_path: Path) -> None:
    import shutil

    other = tmp_path / "other"
    shutil.copytree(SECTOR_MODEL, other)
    specs = driver_specs([str(SECTOR_MODEL), str(other)], ["baseline"])
    assert [s.name for s in specs] == ["model:sector_model", "model:other", "baseline"]


def test_an_internal_error_is_one_line_too(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    import sim.suite

    def broken(*args: object, **kwargs: object) -> None:
        raise ValueError("attempt to get argmax of an empty sequence")

    monkeypatch.setattr(sim.suite, "run_suite", broken)
    argv = ["suite", "--worlds", "corridor", "--drivers", "baseline", "-o", str(tmp_path)]
    assert main([*argv, "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("aisra-sim: internal error: ValueError: attempt")
    with pytest.raises(ValueError):  # --debug shows where
        main([*argv, "--quiet", "--debug"])
