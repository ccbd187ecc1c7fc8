"""The main job end to end, shortened: record, extract, train, DAgger, drive the unseen world."""

from __future__ import annotations

import json

from sim.demo import main


def test_demo_runs_the_whole_pipeline_on_an_unseen_world(tmp_path, capsys) -> None:
    out = tmp_path / "demo_out"
    argv = ["--out", str(out), "--train-worlds", "room,clutter:2", "--minutes", "0.5"]
    argv += ["--dagger-worlds", "house", "--dagger-minutes", "0.3", "--drive-minutes", "0.3"]
    argv += ["--suite-worlds", "gen:clutter:easy:1", "--suite-runs", "1", "--suite-minutes", "0.2"]
    argv += ["--jobs", "1", "--dagger-rounds", "1"]
    assert main([*argv, "--epochs", "3", "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["test_world"] == "corridor"
    assert summary["laser_profile"] == "lds01,clean"  # the recordings take turns
    printed = capsys.readouterr().out
    printed_cmds = [line for line in printed.splitlines() if line.startswith("==")]
    records = [line for line in printed_cmds if line.startswith("== record ")]
    daggers = [line for line in printed_cmds if line.startswith("== dagger ")]
    assert "--laser-profile lds01" in records[0] and "--laser-profile clean" in records[1]
    assert "--laser-profile lds01" in daggers[0]
    assert set(summary["results"]) == {"model", "scripted", "baseline"}
    assert summary["results"]["model"]["elapsed_s"] == 18.0
    assert len(summary["files"]["bags"]) == 3  # two demonstrations, one DAgger round
    assert (out / "drive" / "trajectory.png").is_file()
    assert (out / "drive_round0" / "drive.json").is_file()
    assert (out / "model_round1" / "model.onnx").is_file()
    assert "closed-loop score in world 'corridor'" in printed
    # the short suite at the end: every driver, and the verdict printed
    assert summary["suite"]["worlds"] == ["gen:clutter:easy:1"]
    assert set(summary["suite"]["coverage_pct"]) == {"model", "scripted", "explorer", "baseline"}
    assert "verdict: model" in printed and (out / "suite" / "suite.md").is_file()
    # a re-run starts afresh instead of failing on the bags it wrote before
    assert main([*argv[:-2], "--epochs", "3", "--dagger-rounds", "0", "--quiet"]) == 0
    assert not (out / "model_round1").exists()


def test_demo_refuses_to_test_on_a_training_world(tmp_path, capsys) -> None:
    assert main(["--out", str(tmp_path), "--train-worlds", "room,corridor", "--quiet"]) == 2
    assert "must not be a training world" in capsys.readouterr().err
