"""The node over real DDS learning from the person's corrections: teleop commands are forwarded
on cmd_vel (clamped), each scan they drive updates the ESN readout after the command is
published, and the same scans seen again afterwards give the corrected class; ~/save writes a
model that plain onnxruntime runs to the same class; ~/revert restores the exported readout.
An MLP (the node tests' trained model, last hidden layer as features) adapts the same way."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("torch")
pytestmark = pytest.mark.ros

from geometry_msgs.msg import Twist  # noqa: E402
from sensor_msgs.msg import Joy  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402

from aisra.adaptive_policy import AdaptivePolicy  # noqa: E402
from aisra.policy import OnnxPolicy  # noqa: E402
from aisra.rehearsal import write_rehearsal  # noqa: E402
from harness.client import ScanClient  # noqa: E402
from harness.memory_model import BEAMS, train_memory_model  # noqa: E402
from harness.memory_task import cue_scan  # noqa: E402
from harness.process import NodeProcess  # noqa: E402
from harness.synthetic import canonical_geometry, class_ranges  # noqa: E402

G = canonical_geometry(BEAMS)
HOLD = cue_scan(BEAMS, 0, np.random.default_rng(9), 0.0)
TIMEOUT = 10.0
TELEOP_TIMEOUT = 0.6


@pytest.fixture(scope="module")
def esn_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("esn") / "model"
    train_memory_model(out, "esn")
    return out


@pytest.fixture(scope="module")
def save_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("saved") / "adapted"


@pytest.fixture(scope="module")
def node(
    esn_model: Path, save_dir: Path, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[NodeProcess]:
    params = {
        "model_dir": esn_model,
        "scan_timeout": 5.0,
        "adapt": True,
        "adapt_forgetting": 0.99,
        "teleop_timeout": TELEOP_TIMEOUT,
        "adapt_save_dir": str(save_dir),
        "diagnostics_period": 0.2,
        # TwistStamped: the client matches a command to its scan by stamp (a Twist is matched
        # by the prediction's command, which is the model's, not the person's).
        "use_stamped": True,
        "joy_topic": "joy",
        "joy_deadman_button": 2,
    }
    with NodeProcess(params=params, log_dir=tmp_path_factory.mktemp("ros-log")) as n:
        yield n


@pytest.fixture(scope="module")
def client(node: NodeProcess) -> Iterator[ScanClient]:
    with ScanClient(stamped=True) as c:
        c.wait_connected()
        yield c


def hold_classes(client: ScanClient, n: int) -> list[str]:
    out = []
    for _ in range(n):
        reply = client.request(HOLD, G, timeout=TIMEOUT)
        out.append(client.prediction_for(reply.stamp_ns, TIMEOUT).class_name)
    return out


def answered(
    client: ScanClient,
    send: Callable[[], None],
    scan: np.ndarray,
    expected: tuple[float, float],
) -> None:
    """Send the person's command and then a scan until the node answers ``expected``.

    The command and the scan travel on two topics with no order between them: on a loaded
    machine the command may reach the node after the scan it was meant for, so the first scan
    after a change of command may still get the previous one."""

    def reply() -> bool | None:
        send()
        got = client.request(scan, G, timeout=TIMEOUT).command
        return (got.linear, got.angular) == pytest.approx(expected, abs=1e-6) or None

    client.wait_for(reply, TIMEOUT, f"the command {expected}")


def call(client: ScanClient, kind: type, name: str, request: object) -> object:
    return client._call(client.node.create_client(kind, f"{client.node_name}/{name}"), request, 10)


def diagnostics(client: ScanClient) -> dict[str, str]:
    client.diagnostics.clear()
    client.wait_for(lambda: client.diagnostics or None, TIMEOUT, "diagnostics")
    client.spin(0.5)
    return dict(client.diagnostics[-1])


def test_an_mlp_model_adapts_over_dds(
    synthetic_model: Path, tmp_path_factory: pytest.TempPathFactory
) -> None:
    """The same loop with the trained MLP: its last hidden layer is the features. First in the
    module, so that its node runs before the module's ESN node starts (one node per domain).
    The model has a rehearsal buffer (scans of every class, labelled with its own classes);
    /diagnostics counts the acceptance test's kept and undone blocks of 5 corrections, and
    ~/revert gives the exported readout again."""
    meta = json.loads((synthetic_model / "model.json").read_text())
    assert meta["kind"] == "mlp" and meta["training"]["readout"]["features"] == "features"
    geometry = canonical_geometry(meta["beams"])
    scene = class_ranges("forward_left", geometry, np.random.default_rng(4))
    save = tmp_path_factory.mktemp("mlp-saved") / "adapted"
    model = tmp_path_factory.mktemp("mlp-rehearsal") / "model"
    shutil.copytree(synthetic_model, model)
    rng = np.random.default_rng(8)
    rows = np.stack(
        [class_ranges(c, geometry, rng) for c in meta["classes"] for _ in range(8)]
    ).astype(np.float32)
    exported = AdaptivePolicy(model)
    rows = np.stack([exported.preprocess(r, geometry).ranges for r in rows])
    own = exported.predict_proba(rows).argmax(axis=1)
    write_rehearsal(model, exported.features_of(rows), own)
    params = {
        "model_dir": model,
        "adapt_accept_every": 5,
        "adapt_tolerance": 1.0,  # every block that explains its corrections is kept
        "scan_timeout": 5.0,
        "adapt": True,
        "adapt_forgetting": 1.0,
        "teleop_timeout": 2.0,  # generous: a loaded machine may delay a scan past 0.6 s
        "adapt_save_dir": str(save),
        "diagnostics_period": 0.2,
        "use_stamped": True,
        "stop_distance": 0.0,
    }
    log_dir = tmp_path_factory.mktemp("ros-log-mlp")
    with NodeProcess(params=params, log_dir=log_dir) as n, ScanClient(stamped=True) as c:
        c.wait_connected()
        n.wait_ready()
        c.set_enabled(True)

        def predicted() -> str:
            reply = c.request(scene, geometry, timeout=TIMEOUT)
            return c.prediction_for(reply.stamp_ns, TIMEOUT).class_name

        before = [predicted() for _ in range(3)][-1]
        target = next(k for k in ("right", "left") if k != before)
        lin, ang = meta["velocities"][target]
        teleop = c.node.create_publisher(Twist, "teleop_cmd_vel", 10)
        c.wait_for(lambda: teleop.get_subscription_count() or None, TIMEOUT, "teleop sub")

        def person() -> tuple[float, float]:
            t = Twist()
            t.linear.x, t.angular.z = float(lin), float(ang)
            teleop.publish(t)
            c.spin(0.05)
            reply = c.request(scene, geometry, timeout=TIMEOUT)
            return reply.command.linear, reply.command.angular

        # The first command may reach the node after the next scan on a loaded machine: wait
        # until the node has it, then every scan must give the person's command.
        c.wait_for(lambda: person() == pytest.approx((lin, ang)) or None, TIMEOUT, "teleop")
        for _ in range(20):
            assert person() == pytest.approx((lin, ang))
        diag = diagnostics(c)
        assert diag["adaptable"] == "true" and int(diag["adapt_updates"]) >= 20
        assert f"{target}:" in diag["adapt_corrections"]
        assert diag["adapt_rehearsal"] == str(len(rows))
        kept, undone = int(diag["adapt_kept"]), int(diag["adapt_undone"])
        assert kept >= 1 and kept + undone == int(diag["adapt_updates"]) // 5
        c.wait_for_diagnostics(
            lambda d: d["teleop_active"] == "false", TIMEOUT, "the person letting go"
        )
        assert [predicted() for _ in range(3)][-1] == target
        saved = call(c, Trigger, "save", Trigger.Request())
        assert saved.success  # type: ignore[attr-defined]
        plain = OnnxPolicy(save)
        probs = plain.predict_proba(plain.preprocess(scene, geometry).ranges)[0]
        assert plain.classes[int(probs.argmax())] == target
        assert (save / "rehearsal.npz").is_file()  # the buffer goes with the adapted model
        reverted = call(c, Trigger, "revert", Trigger.Request())
        assert reverted.success  # type: ignore[attr-defined]
        assert [predicted() for _ in range(3)][-1] == before
        assert int(diagnostics(c)["adapt_kept"]) == kept  # the history stays


def test_teleop_is_forwarded_and_corrections_change_the_class(
    node: NodeProcess, client: ScanClient, esn_model: Path, save_dir: Path
) -> None:
    node.wait_ready()
    meta = json.loads((esn_model / "model.json").read_text())
    client.set_enabled(True)
    before = hold_classes(client, 15)[-1]
    target = next(c for c in meta["classes"] if c != before)
    lin, ang = meta["velocities"][target]
    teleop = client.node.create_publisher(Twist, "teleop_cmd_vel", 10)
    client.wait_for(lambda: teleop.get_subscription_count() or None, TIMEOUT, "teleop sub")

    def person(linear: float, angular: float) -> None:
        t = Twist()
        t.linear.x, t.angular.z = linear, angular
        teleop.publish(t)
        client.spin(0.05)

    # A command beyond the clamps is clamped; the person's command is what the node publishes.
    answered(client, lambda: person(0.0, 50.0), HOLD, (0.0, 2.84))  # max_angular
    answered(client, lambda: person(lin, ang), HOLD, (lin, ang))
    client.set_enabled(True)  # start the memory afresh, as the person takes over
    for _ in range(30):
        person(lin, ang)
        reply = client.request(HOLD, G, timeout=TIMEOUT)
        assert (reply.command.linear, reply.command.angular) == pytest.approx((lin, ang), abs=1e-6)
    diag = diagnostics(client)
    assert diag["adapt"] == "true" and int(diag["adapt_updates"]) >= 30
    assert f"{target}:" in diag["adapt_corrections"] and float(diag["adapt_drift"]) > 0
    assert diag["adapt_rehearsal"] == "none"  # this model has no buffer: nothing replayed
    client.wait_for_diagnostics(  # the person lets go
        lambda d: d["teleop_active"] == "false", TIMEOUT, "the person letting go"
    )
    client.set_enabled(True)
    after = hold_classes(client, 15)
    assert after[-1] == target and after[-1] != before
    reply = client.request(HOLD, G, timeout=TIMEOUT)  # the model drives again: its command
    assert (reply.command.linear, reply.command.angular) == pytest.approx((lin, ang), abs=1e-6)

    saved = call(client, Trigger, "save", Trigger.Request())
    assert saved.success and Path(saved.message) == save_dir  # type: ignore[attr-defined]
    prov = json.loads((save_dir / "model.json").read_text())["training"]["adapted"]
    assert prov["forgetting"] == 0.99 and prov["corrections"][target] >= 30
    plain = OnnxPolicy(save_dir)
    plain.reset_state()
    probs = [plain.step_proba(plain.preprocess(HOLD, G).ranges) for _ in range(15)]
    assert plain.classes[int(probs[-1].argmax())] == target

    reverted = call(client, Trigger, "revert", Trigger.Request())
    assert reverted.success  # type: ignore[attr-defined]
    client.set_enabled(True)
    assert hold_classes(client, 15)[-1] == before
    off = call(client, SetBool, "adapt", SetBool.Request(data=False))
    assert off.success and diagnostics(client)["adapt"] == "false"  # type: ignore[attr-defined]


def no_command_for(client: ScanClient, ranges: np.ndarray) -> bool:
    stamp, _ = client.publish_scan(ranges, G)
    client.prediction_for(stamp, TIMEOUT)  # the node saw the scan
    client.spin(0.3)
    return stamp not in client.stamped_commands


def test_stop_zone_twist_mux_mode_and_the_joystick(node: NodeProcess, client: ScanClient) -> None:
    node.wait_ready()
    client.set_enabled(True)
    teleop = client.node.create_publisher(Twist, "teleop_cmd_vel", 10)
    joy = client.node.create_publisher(Joy, "joy", 10)
    client.wait_for(lambda: joy.get_subscription_count() or None, TIMEOUT, "joy sub")
    client.wait_for(lambda: teleop.get_subscription_count() or None, TIMEOUT, "teleop sub")
    blocked = HOLD.copy()
    blocked[[35, 0, 1]] = 0.12  # an obstacle straight ahead, inside the 0.2 m stop zone

    def person(linear: float, angular: float) -> None:
        t = Twist()
        t.linear.x, t.angular.z = linear, angular
        teleop.publish(t)
        client.spin(0.05)

    # The stop zone stops the person's forward motion, not their turning.
    answered(client, lambda: person(0.2, 0.5), blocked, (0.0, 0.5))
    for _ in range(3):
        person(0.2, 0.5)
        reply = client.request(blocked, G, timeout=TIMEOUT)
        assert (reply.command.linear, reply.command.angular) == pytest.approx((0.0, 0.5))

    # With a twist_mux giving teleop priority the node stays silent while the person drives ...
    assert client.set_parameters({"teleop_forward": False}) == [(True, "")]
    client.wait_for(
        lambda: (person(0.1, 0.0), no_command_for(client, HOLD))[1] or None, TIMEOUT, "silence"
    )
    for _ in range(3):
        person(0.1, 0.0)
        assert no_command_for(client, HOLD)
    client.wait_for_diagnostics(
        lambda d: d["teleop_active"] == "false", TIMEOUT, "the person letting go"
    )
    # ... and drives again once they stop.
    reply = client.request(HOLD, G, timeout=TIMEOUT)
    pred = client.prediction_for(reply.stamp_ns, TIMEOUT)
    assert (reply.command.linear, reply.command.angular) == (pred.linear, pred.angular)
    assert client.set_parameters({"teleop_forward": True}) == [(True, "")]

    # /joy: only while the dead-man button (2) is held; full deflection is max_linear. The
    # person's command holds far longer than the test waits, so only the release can end it.
    assert client.set_parameters({"teleop_timeout": 60.0}) == [(True, "")]
    try:
        # The person's last Twist timed out above: a longer timeout set now does not revive it.
        reply = client.request(HOLD, G, timeout=TIMEOUT)
        pred = client.prediction_for(reply.stamp_ns, TIMEOUT)
        assert (reply.command.linear, reply.command.angular) == (pred.linear, pred.angular)

        def stick(button: int, linear_axis: float, angular_axis: float) -> None:
            m = Joy()
            m.buttons = [0, 0, button]
            m.axes = [angular_axis, linear_axis]
            joy.publish(m)
            client.spin(0.05)

        answered(client, lambda: stick(1, 0.5, -1.0), HOLD, (0.11, -2.84))

        def models_command() -> bool | None:
            stick(0, 0.5, -1.0)  # released: the model drives again
            reply = client.request(HOLD, G, timeout=TIMEOUT)
            pred = client.prediction_for(reply.stamp_ns, TIMEOUT)
            return (reply.command.linear, reply.command.angular) == (
                pred.linear,
                pred.angular,
            ) or None

        client.wait_for(models_command, TIMEOUT, "the model's command after the release")
        assert diagnostics(client)["teleop_active"] == "false"
    finally:
        assert client.set_parameters({"teleop_timeout": TELEOP_TIMEOUT}) == [(True, "")]
