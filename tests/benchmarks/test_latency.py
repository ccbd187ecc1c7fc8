"""aisra-bench: short runs of the real benchmark (few iterations); figures checked, never timed."""

from __future__ import annotations

import itertools
import json
import os
import platform
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from aisra.errors import AisraError, ModelError
from aisra.policy import OnnxPolicy
from aisra.scan import preprocess_scan
from benchmarks.latency import cli
from benchmarks.latency.end_to_end import E2EConfig, ros_unavailable, run_end_to_end
from benchmarks.latency.models import dense_chain_from_onnx
from benchmarks.latency.platform_info import platform_info
from benchmarks.latency.report import goals
from benchmarks.latency.sched import per_scan as sched_per_scan
from benchmarks.latency.sched import sched_times, thread_sched_times
from benchmarks.latency.timing import SUMMARY_KEYS, summarize
from harness.synthetic import FINE720, LDS01, as_message_ranges, room_ranges

SCANS = 300
PER_SCAN_CASES = {
    "timer",
    "preprocess",
    "preprocess_720",
    "ort_1t",
    "pipeline_ort_1t",
    "pipeline_ort_default",
    "pipeline_720_ort_1t",
    "pipeline_numpy",
    "pipeline_torch",
    "controller_step",
    "controller_step_clearance",  # the same with the clearance sweep on
    "controller_step_markers",  # the same and its ~/markers (benchmarks.latency.markers)
    # models with memory (benchmarks.latency.temporal), the state carried from scan to scan
    "controller_history",
    "controller_esn200",
    "controller_esn400",
    # learning from corrections (benchmarks.latency.adapt)
    *(
        f"{case}_{name}" if case == "rls_update" else f"controller_{name}_{case}"
        for name in ("esn400", "mlp")
        for case in ("rls_update", "unadapted", "adapted", "learning")
    ),
    "controller_esn1000",
}


def check_summary(name: str, s: dict[str, Any], n: int | None = None) -> None:
    values = [s[k] for k in SUMMARY_KEYS]
    assert all(np.isfinite(v) and v > 0 for v in values), (name, s)
    assert s["min_us"] <= s["p50_us"] <= s["p90_us"] <= s["p99_us"] <= s["max_us"], (name, s)
    assert s["min_us"] <= s["mean_us"] <= s["max_us"], (name, s)
    if n is not None:
        assert s["n"] == n, (name, s)
    if "preempted_share" in s:  # Linux: samples the kernel preempted are counted
        assert 0.0 <= s["preempted_share"] < 1.0
        quiet = s["unpreempted"]
        check_summary(f"{name} not preempted", quiet)
        assert quiet["n"] == round(s["n"] * (1 - s["preempted_share"]))
        assert s["min_us"] <= quiet["p99_us"] <= s["max_us"]


def bench(model: Path, out: Path, *extra: str) -> int:
    """A short ``aisra-bench --model MODEL -o OUT`` run."""
    return cli.main(["--model", str(model), "-o", str(out), "--warmup", "0", "--quiet", *extra])


@pytest.fixture(scope="module")
def default_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """One short run with no --model: builds and exports the default network."""
    out = tmp_path_factory.mktemp("bench")
    code = cli.main(["-o", str(out), "--scans", str(SCANS), "--warmup", "20", "--quiet"])
    assert code == 0
    return out, json.loads((out / "bench.json").read_text())


def test_default_run_has_every_figure_positive_and_ordered(default_run):
    out, result = default_run
    cases = result["per_scan"]["cases"]
    assert set(cases) == PER_SCAN_CASES
    if sys.platform.startswith("linux"):  # getrusage(RUSAGE_THREAD) counts preemptions
        assert all("preempted_share" in s for s in cases.values())
    for name, s in cases.items():
        check_summary(name, s, SCANS)
        if name != "timer" and not name.startswith("rls_update"):  # a part, not a path
            r = s["ratios"]
            assert r["p99_share_of_budget"] > 0 and r["tx2_over_p50"] > r["i7_over_p50"] > 0
    assert "timer" not in [k for k, v in cases.items() if "ratios" in v]
    assert result["per_scan"]["skipped"] == {}
    assert result["command"] == f"aisra-bench -o {out} --scans {SCANS} --warmup 20 --quiet"
    share = result["per_scan"]["runqueue_wait_share"]
    assert share is None or 0.0 <= share < 1.0
    relative = result["per_scan"]["p50_relative_to_pipeline"]
    assert relative["pipeline_ort_1t"] == 1.0 and set(relative) == PER_SCAN_CASES - {"timer"}
    assert result["end_to_end"] == {"skipped": "not asked for (run with --ros)"}
    assert result["goals"]["pipeline_p99_le_50us"]["measured_us"] == pytest.approx(
        cases["pipeline_ort_1t"]["p99_us"]
    )
    assert result["goals"]["e2e_200hz_p99_le_2ms"]["met"] is None
    esn_goal = result["goals"]["esn400_controller_p50_le_2x_mlp"]
    assert esn_goal["measured_ratio"] == pytest.approx(
        cases["controller_esn400"]["p50_us"] / cases["controller_step"]["p50_us"]
    )
    adapt_goal = result["goals"]["learning_on_command_p50_le_1.1x"]
    for name, plain in (("esn400", "controller_esn400"), ("mlp", "controller_step")):
        assert adapt_goal[f"{name}_adapted_ratio"] == pytest.approx(
            cases[f"controller_{name}_adapted"]["p50_us"] / cases[plain]["p50_us"]
        )
        assert adapt_goal[f"{name}_update_p99_us"] == cases[f"rls_update_{name}"]["p99_us"]
        # learning in the callback costs the update on top of the command's path
        assert cases[f"controller_{name}_learning"]["p50_us"] > cases[plain]["p50_us"]
    # a 400-unit readout's update costs more than the MLP's 184-feature one
    assert cases["rls_update_esn400"]["p50_us"] > cases["rls_update_mlp"]["p50_us"]
    # a bigger reservoir costs more per scan
    assert cases["controller_esn1000"]["p50_us"] > cases["controller_esn200"]["p50_us"]


def test_default_model_is_the_360_184_184_3_network_and_runtimes_agree(default_run):
    out, result = default_run
    policy = OnnxPolicy(out / "model")
    assert policy.meta.beams == 360 and policy.classes == ["forward", "left", "right"]
    chain = dense_chain_from_onnx(out / "model")
    assert [layer.weight.shape for layer in chain.layers] == [(360, 184), (184, 184), (184, 3)]
    assert all(layer.bias is not None and np.abs(layer.bias).max() > 0 for layer in chain.layers)
    # The numpy reference computes what onnxruntime does, on realistic scans.
    raw = room_ranges(LDS01, 32, seed=7)
    x = preprocess_scan(raw, LDS01).ranges
    np.testing.assert_allclose(chain.forward(x), policy.predict_proba(x), atol=1e-5)
    parity = result["per_scan"]["parity_max_abs_diff"]
    assert set(parity) == {"ort_default", "numpy", "torch"}
    assert result["per_scan"]["parity_ok"] and max(parity.values()) <= 1e-5


def test_outputs_name_the_platform_and_the_references(default_run):
    out, result = default_run
    p = result["platform"]
    assert p["arch"] == platform.machine()
    assert p["python"] == platform.python_version()
    assert "CPUExecutionProvider" in p["onnxruntime_providers"]
    assert p["cores"] >= 1 and p["cpu"]
    assert result["references"]["scan_budget_ms"] == 200.0
    md = (out / "bench.md").read_text()
    for name in PER_SCAN_CASES:
        assert f"| {name} |" in md
    assert "TX2 210 ms / p50" in md and p["cpu"] in md


def test_same_model_again_with_model_flag(default_run, tmp_path, capsys):
    out, _ = default_run
    code = bench(out / "model", tmp_path, "--scans", "50")
    assert code == 0
    result = json.loads((tmp_path / "bench.json").read_text())
    assert result["model"]["dir"] == str(out / "model")
    assert not (tmp_path / "model").exists()  # nothing built
    assert "pipeline_ort_1t" in capsys.readouterr().out  # the table on stdout


def test_controller_step_settings_from_a_params_file_and_options(tmp_path, capsys):
    """The controller_step cases take the settings as every tool that drives a model does."""
    sector = Path(__file__).resolve().parents[1] / "fixtures" / "sector_model"
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    stop_distance: 0.3\n", encoding="utf-8")
    argv = ["--scans", "20", "--no-temporal", "--params-file", str(params), "--smoothing", "3"]
    assert bench(sector, tmp_path / "o", *argv) == 0
    result = json.loads((tmp_path / "o" / "bench.json").read_text())
    assert result["per_scan"]["controller_settings"] == {"stop_distance": 0.3, "smoothing": 3}
    assert {"controller_step", "controller_step_clearance"} <= set(result["per_scan"]["cases"])
    params.write_text("/**:\n  ros__parameters:\n    smoothin: 3\n", encoding="utf-8")
    assert bench(sector, tmp_path / "bad", "--params-file", str(params)) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert str(params) in err and "'smoothin' is not a parameter" in err
    assert not (tmp_path / "bad" / "bench.json").exists()


def test_bad_model_dir_is_one_line_exit_2_and_no_output(tmp_path, capsys):
    code = cli.main(["--model", str(tmp_path / "nope"), "-o", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "model.json" in err
    assert not (tmp_path / "o" / "bench.json").exists()


def test_missing_provider_is_a_clear_error(default_run, tmp_path, capsys):
    out, _ = default_run
    code = bench(
        out / "model", tmp_path, "--providers", "TensorrtExecutionProvider,CUDAExecutionProvider"
    )
    err = capsys.readouterr().err
    assert code == 2
    assert "TensorrtExecutionProvider" in err and "CPUExecutionProvider" in err
    assert not (tmp_path / "bench.json").exists()


def test_without_torch_model_is_required(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(cli, "torch_available", lambda: False)
    code = cli.main(["-o", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "--model" in err and "PyTorch" in err
    assert list(tmp_path.iterdir()) == []


def test_numpy_reference_refuses_a_graph_it_does_not_know(tmp_path):
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper

    graph = helper.make_graph(
        [helper.make_node("Tanh", ["x"], ["y"])],
        "g",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 360])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 360])],
    )
    onnx.save(helper.make_model(graph), str(tmp_path / "model.onnx"))
    with pytest.raises(ModelError, match="Tanh"):
        dense_chain_from_onnx(tmp_path)


def test_room_scans_look_like_a_lidar():
    for geometry in (LDS01, FINE720):
        r = room_ranges(geometry, 50, seed=3)
        assert r.shape == (50, geometry.count) and r.dtype == np.float32
        missing = r == 0.0
        assert 0.01 < missing.mean() < 0.5  # dropouts and out-of-range beams
        valid = r[~missing]
        assert valid.min() >= geometry.range_min and valid.max() <= geometry.range_max
    msgs = as_message_ranges(room_ranges(LDS01, 2))
    assert msgs[0].typecode == "f" and len(msgs[0]) == 360


def test_summarize_in_microseconds():
    s = summarize([2000, 2000, 2000, 4000])
    assert s["n"] == 4 and s["p50_us"] == 2.0 and s["max_us"] == 4.0 and s["mean_us"] == 2.5
    assert s["min_us"] == 2.0
    # Ranks 3·0.9 = 2.7 and 3·0.99 = 2.97 between 2 µs and 4 µs: 2 + 0.7·2, 2 + 0.97·2.
    assert s["p90_us"] == pytest.approx(3.4) and s["p99_us"] == pytest.approx(3.94)
    with pytest.raises(ValueError):
        summarize([])


def test_goals_hold_the_measured_p99_against_the_targets():
    per_scan = {"cases": {"pipeline_ort_1t": {"p99_us": 50.5, "unpreempted": {"p99_us": 42.0}}}}
    e2e = {"cases": {"e2e_5hz": {"p99_us": 1999.0}, "e2e_200hz": {"p99_us": 2000.5}}}
    g = goals(per_scan, e2e)
    assert g["pipeline_p99_le_50us"] == {"measured_us": 50.5, "met": False}
    assert g["pipeline_p99_not_preempted_le_50us"] == {"measured_us": 42.0, "met": True}
    assert g["e2e_5hz_p99_le_2ms"] == {"measured_us": 1999.0, "met": True}
    assert g["e2e_200hz_p99_le_2ms"] == {"measured_us": 2000.5, "met": False}
    # A goal exactly on its target is met; one not measured is neither met nor missed.
    g = goals({"cases": {"pipeline_ort_1t": {"p99_us": 50.0}}}, None)
    assert g["pipeline_p99_le_50us"]["met"] is True
    assert g["pipeline_p99_not_preempted_le_50us"] == {"measured_us": None, "met": None}
    assert (
        g["e2e_5hz_p99_le_2ms"] == g["e2e_200hz_p99_le_2ms"] == {"measured_us": None, "met": None}
    )


def test_sched_times_of_this_process():
    before = sched_times(os.getpid())
    if before is None:
        pytest.skip("no /proc/PID/task/*/schedstat on this kernel")
    sum(i * i for i in range(200_000))  # some CPU work
    t = sched_per_scan(before, sched_times(os.getpid()), 2)
    assert t is not None and t["cpu_us_per_scan"] > 0 and t["runqueue_wait_us_per_scan"] >= 0
    assert sched_times(2**22 + 12345) is None  # no such process
    own = thread_sched_times()
    process = sched_times(os.getpid())
    assert own is not None and process is not None and 0 < own.cpu_ns <= process.cpu_ns


def test_platform_info_reports_the_ros_distribution():
    info = platform_info()
    try:
        import rclpy  # noqa: F401
    except ImportError:
        assert info["ros_distro"] is None or info["rclpy"] is None
    else:
        assert info["ros_distro"]


def test_ros_part_says_why_without_rclpy(monkeypatch):
    monkeypatch.setitem(sys.modules, "rclpy", None)
    why = ros_unavailable()
    assert why is not None and "rclpy" in why


@pytest.mark.ros
def test_ros_end_to_end_short(default_run, tmp_path):
    pytest.importorskip("rclpy")
    out, _ = default_run
    code = bench(
        out / "model", tmp_path, "--scans", "50", "--ros", "--ros-duration", "1",
        "--ramp-duration", "0.3",
    )  # fmt: skip
    assert code == 0
    result = json.loads((tmp_path / "bench.json").read_text())
    e2e = result["end_to_end"]
    assert "skipped" not in e2e
    cases = e2e["cases"]
    for name, sent in (("e2e_5hz", 5), ("e2e_200hz", 200)):
        s = cases[name]
        assert s["sent"] == sent and s["answered"] == s["n"] > 0
        check_summary(name, s)
        assert s["ratios"]["p99_share_of_budget"] > 0
    assert cases["e2e_5hz"]["dropped"] == 0
    node_sched = cases["e2e_200hz"]["sched"]["node"]
    assert node_sched is None or node_sched["cpu_us_per_scan"] > 0
    parts = ("driver_publish_200hz", "serialise_laserscan_360", "deserialise_twiststamped",
             "executor_spin_once")  # fmt: skip
    for name in parts:
        check_summary(name, cases[name])
    ramp = e2e["ramp"]
    assert ramp and (ramp[0]["rate_hz"], ramp[0]["attempt"]) == (100.0, 1)
    for prev, step in itertools.pairwise(ramp):
        if step["rate_hz"] == prev["rate_hz"]:  # a second try only after a failed first one
            assert (prev["attempt"], step["attempt"], prev["sustained"]) == (1, 2, False)
        else:  # the ramp climbs only from a rate it sustained
            assert step["rate_hz"] > prev["rate_hz"] and step["attempt"] == 1 and prev["sustained"]
    assert ramp[-1]["sustained"] or ramp[-1]["attempt"] == 2  # it gives up after two tries
    for step in ramp:
        assert 0 <= step["answered"] <= step["sent"]  # each scan answered at most once
        assert step["driver_stalls"] < step["sent"]  # the first scan is never late
    sustained = [step["rate_hz"] for step in ramp if step["sustained"]]
    assert e2e["max_sustained_hz"] == (max(sustained) if sustained else None)
    node = e2e["profile"]["node_us_per_scan"]
    assert e2e["profile"]["node_scans"] > 0
    assert node["publish_us"] > 0 and node["take_us"] > 0 and node["controller_step_us"] > 0
    assert (tmp_path / "profile_node.txt").read_text().count("_on_scan") >= 1
    assert e2e["notes"]
    assert result["goals"]["e2e_5hz_p99_le_2ms"]["measured_us"] == cases["e2e_5hz"]["p99_us"]
    # ~/markers at 5 Hz: the node's CPU per scan with them off and on, side by side
    markers = e2e["markers_cpu"]
    assert markers["marker_messages"]["off"] == 0 < markers["marker_messages"]["on"]
    assert markers["on"]["cpu_us_per_scan"] > 0 and markers["off"]["cpu_us_per_scan"] > 0
    goal = result["goals"]["markers_5hz_cpu_le_10pct"]
    assert goal["measured_share"] == markers["extra_share"]
    assert goal["met"] == (markers["extra_share"] <= 0.10)
    assert len(markers["round_shares"]) == 4  # each round's on over off
    # the floor: one short marker message more, published after a command, in another process
    floor = markers["floor"]
    assert floor["twist_us"] > 0 and floor["twist_and_marker_us"] > 0
    assert floor["extra_us"] == floor["twist_and_marker_us"] - floor["twist_us"]
    assert goal["floor_share"] == floor["extra_us"] / markers["off"]["cpu_us_per_scan"]


@pytest.mark.ros
def test_ros_node_that_cannot_start_is_one_error(tmp_path):
    pytest.importorskip("rclpy")
    with pytest.raises(AisraError, match="aisra-node exited with status 2"):
        run_end_to_end(E2EConfig(tmp_path, duration=0.5, profile=False), quiet=True)


@pytest.mark.parametrize("bad", ["multi", "single,single", "", "single,fast"])
def test_bad_executors_are_one_line_exit_2(tmp_path, capsys, bad):
    code = bench(tmp_path / "no-model", tmp_path, "--scans", "50", "--executors", bad)
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "--executors" in err and repr(bad) in err
    assert not (tmp_path / "bench.json").exists()


def test_runs_of_one_rate_merge_into_one():
    from benchmarks.latency.end_to_end import RateRun, merge_runs

    a = RateRun(200.0, 200.0, 4, np.array([1, 2, 3], np.int64), np.ones(4, np.int64), [{}], 1)
    b = RateRun(200.0, 100.0, 2, np.array([4, 5], np.int64), np.ones(2, np.int64), [], 2)
    m = merge_runs([a, b])
    assert (m.sent, m.answered, m.dropped, m.driver_stalls) == (6, 5, 1, 3)
    assert m.achieved_hz == pytest.approx(6 / (4 / 200 + 2 / 100))  # scans over their seconds
    assert m.latencies_ns.tolist() == [1, 2, 3, 4, 5] and len(m.diagnostics) == 1


@pytest.mark.ros
def test_ros_executors_side_by_side():
    """Two executors, alternating in rounds: each its own cases, the first's under the old names."""
    pytest.importorskip("rclpy.experimental", reason="this rclpy has no EventsExecutor")
    cfg = E2EConfig(
        Path(__file__).resolve().parents[1] / "fixtures" / "sector_model",  # torch-free
        duration=0.4,
        ramp_duration=0.2,
        ramp_max_hz=100.0,
        profile=False,
        executors=("single", "events"),
        rounds=2,
    )
    e2e = run_end_to_end(cfg, quiet=True)
    cases = e2e["cases"]
    assert (e2e["executors"], e2e["side_by_side_rounds"]) == (["single", "events"], 2)
    assert e2e["node_params"]["executor"] == "single"
    for key, rate in (("5hz", 5.0), ("200hz", 200.0)):
        per_round = max(2, round(rate * cfg.duration / cfg.rounds))
        for name, executor in ((f"e2e_{key}", "single"), (f"e2e_{key}_events", "events")):
            s = cases[name]
            assert s["executor"] == executor and s["sent"] == 2 * per_round, (name, s)
            assert s["answered"] == s["n"] > 0
            check_summary(name, s)
    assert "driver_publish_200hz_events" not in cases and "driver_publish_200hz" in cases
    assert [step["rate_hz"] for step in e2e["ramp"]][:1] == [100.0]  # the first executor's
    assert any("executor events against single" in line for line in e2e["notes"])
