"""The node over real DDS with a model that has memory: an ESN carries its state from scan to
scan, so identical scans get different classes depending on what came before; the watchdog and a
stamp jump make it forget; an unknown model kind is one FATAL line and exit 2."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("torch")
pytestmark = pytest.mark.ros

from harness.client import ScanClient  # noqa: E402
from harness.memory_model import BEAMS, train_memory_model  # noqa: E402
from harness.memory_task import cue_scan  # noqa: E402
from harness.process import NodeProcess  # noqa: E402
from harness.synthetic import canonical_geometry  # noqa: E402

G = canonical_geometry(BEAMS)
RNG = np.random.default_rng(0)
REST = [cue_scan(BEAMS, 0, RNG, 0.0) for _ in range(3)]
HOLD = cue_scan(BEAMS, 0, np.random.default_rng(9), 0.0)
TIMEOUT = 10.0


@pytest.fixture(scope="module")
def esn_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("esn") / "model"
    train_memory_model(out, "esn")
    return out


@pytest.fixture(scope="module")
def node(esn_model: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[NodeProcess]:
    with NodeProcess(
        params={"model_dir": esn_model, "scan_timeout": 0.5},
        log_dir=tmp_path_factory.mktemp("ros-log"),
    ) as n:
        yield n


def classes_of(client: ScanClient, rows: list[np.ndarray]) -> list[str]:
    out = []
    for r in rows:
        reply = client.request(r, G, timeout=TIMEOUT)
        assert reply.prediction is not None
        out.append(reply.prediction.class_name)
    return out


def cue(side: int) -> list[np.ndarray]:
    rng = np.random.default_rng(1)
    return [cue_scan(BEAMS, side, rng, 0.0) for _ in range(3)]


def test_start_up_line_names_the_kind(node: NodeProcess) -> None:
    assert "kind esn" in node.wait_ready()


def test_identical_scans_get_the_class_their_past_gives(client: ScanClient) -> None:
    """The hold scan is the same array each time; only the node's memory of the cue tells
    'left' from 'right'."""
    for side, turn in ((1, "right"), (-1, "left"), (1, "right")):
        classes_of(client, [*REST, *cue(side)])
        assert classes_of(client, [HOLD, HOLD, HOLD]) == [turn] * 3


def test_the_watchdog_and_a_stamp_jump_make_it_forget(client: ScanClient) -> None:
    classes_of(client, [*REST, *REST])
    fresh = classes_of(client, [HOLD])[0]  # after a long rest the memory holds no cue
    for side, turn in ((1, "right"), (-1, "left")):
        if turn == fresh:
            continue
        classes_of(client, [*REST, *cue(side)])
        # no scan for scan_timeout (0.5 s): the watchdog fires and resets the state
        client.wait_for_diagnostics(
            lambda d: d["message"] == "no scans (watchdog)", TIMEOUT, "the watchdog"
        )
        assert classes_of(client, [HOLD]) == [fresh]
        classes_of(client, [*REST, *cue(side)])
        jump = client.next_stamp() + 5_000_000_000  # 5 s ahead: more than the 1 s reset gap
        reply = client.request(HOLD, G, stamp_ns=jump, timeout=TIMEOUT)
        assert reply.prediction is not None and reply.prediction.class_name == fresh
        return
    pytest.fail("the fresh state predicts neither turn, so every case was skipped")


def test_an_unknown_model_kind_is_one_fatal_line(esn_model: Path, tmp_path: Path) -> None:
    model = tmp_path / "model"
    shutil.copytree(esn_model, model)
    meta = json.loads((model / "model.json").read_text())
    meta["kind"] = "lstm"
    (model / "model.json").write_text(json.dumps(meta))
    node = NodeProcess(params={"model_dir": model}, log_dir=tmp_path / "log")
    node.start()
    try:
        code = node.wait_exit(30)
    finally:
        node.stop()
    fatal = [line for line in node.lines if "FATAL" in line]
    assert code == 2, node.output
    assert len(fatal) == 1 and "model kind 'lstm' is not one this AISRA knows" in fatal[0]
    assert "Traceback" not in node.output
