"""The robot's code stays within Python 3.10 and the rclpy that ROS 2 Humble has (JetPack 6).

Humble cannot be installed here (it is not on the package index), so: every module that goes to
the robot parses with Python 3.10's grammar and uses no standard-library name newer than 3.10;
the rclpy APIs it uses are :data:`RCLPY_APIS`, each with the release that brought it (all
before Humble, rclpy 3.3); a use not in that table fails here until someone has checked it
against Humble and added it. The robot venv ``jazzy-3.10`` of ``test_robot_envs.py`` runs the
installed node and its tests on a real Python 3.10 as well.
"""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
ROBOT_MODULES = sorted(
    [p for p in (REPO / "ros_nodes").glob("*.py") if p.name != "setup.py"]
    + list((REPO / "aisra").glob("*.py"))
    + [REPO / "ros_nodes" / "launch" / "aisra.launch.py", REPO / "ros_nodes" / "setup.py"]
)

# Standard-library names added after Python 3.10 (module, or module.attribute).
NEWER_THAN_310 = {
    "tomllib": "3.11",
    "typing.Self": "3.11",
    "typing.LiteralString": "3.11",
    "typing.Never": "3.11",
    "typing.assert_never": "3.11",
    "typing.assert_type": "3.11",
    "typing.reveal_type": "3.11",
    "typing.Required": "3.11",
    "typing.NotRequired": "3.11",
    "typing.dataclass_transform": "3.11",
    "typing.override": "3.12",
    "typing.TypeAliasType": "3.12",
    "datetime.UTC": "3.11",
    "enum.StrEnum": "3.11",
    "enum.verify": "3.11",
    "enum.ReprEnum": "3.11",
    "asyncio.TaskGroup": "3.11",
    "asyncio.timeout": "3.11",
    "contextlib.chdir": "3.11",
    "hashlib.file_digest": "3.11",
    "itertools.batched": "3.12",
    "math.cbrt": "3.11",
    "math.exp2": "3.11",
    "operator.call": "3.11",
    "ExceptionGroup": "3.11",
    "BaseExceptionGroup": "3.11",
}

# Every rclpy API the node uses, and the ROS 2 release that brought it (Humble is rclpy 3.3).
RCLPY_APIS = {
    "rclpy.init": "Ardent (signal_handler_options: Galactic)",
    "rclpy.ok": "Ardent",
    "rclpy.try_shutdown": "Galactic",
    "rclpy.logging": "Bouncy",
    "rclpy.logging.get_logger": "Bouncy",
    "rclpy.duration.Duration": "Crystal",
    "rclpy.exceptions.ParameterException": "Foxy",
    "rclpy.executors.ExternalShutdownException": "Galactic",
    "rclpy.executors.SingleThreadedExecutor": "Ardent",
    "rclpy.node.Node": "Ardent",
    "rclpy.parameter.Parameter": "Bouncy (declaring by Parameter.Type alone: Galactic)",
    "rclpy.qos.qos_profile_sensor_data": "Ardent",
    "rclpy.signals.SignalHandlerOptions": "Galactic",
    "rclpy.time.Time": "Crystal",
    # Methods and properties on the node, its publishers, subscriptions, timers, loggers, clock
    "add_on_set_parameters_callback": "Foxy",
    "create_publisher": "Ardent",
    "create_subscription": "Ardent",
    "create_service": "Ardent",
    "create_timer": "Ardent",
    "declare_parameter": "Dashing",
    "destroy_node": "Ardent",
    "get_clock": "Crystal",
    "get_logger": "Bouncy",
    "get_parameter_or": "Crystal",
    "get_subscription_count": "Eloquent",
    "publish": "Ardent",
    "reset": "Ardent (Timer.reset)",
    "spin_once": "Ardent",
    "timer_period_ns": "Crystal (settable)",
    "topic_name": "Galactic",
    "wait_for_all_acked": "Galactic",
    "add_node": "Ardent",
    "now": "Crystal",
    "to_msg": "Crystal",
    "info": "Bouncy",
    "warning": "Galactic (warn: Bouncy)",
    "error": "Bouncy",
    "fatal": "Bouncy",
}


def _attribute_chain(node: ast.AST) -> str | None:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        return ".".join([node.id, *reversed(parts)])
    return None


@pytest.mark.parametrize("path", ROBOT_MODULES, ids=lambda p: str(p.relative_to(REPO)))
def test_parses_with_python_310_grammar_and_library(path: Path) -> None:
    source = path.read_text(encoding="utf-8")
    tree = ast.parse(source, str(path), feature_version=(3, 10))
    compile(tree, str(path), "exec", dont_inherit=True)
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Attribute):
            chain = _attribute_chain(node)
            names = [chain] if chain else []
        elif isinstance(node, ast.Name):
            names = [node.id]
        for name in names:
            assert name not in NEWER_THAN_310, (
                f"{path.relative_to(REPO)}:{getattr(node, 'lineno', '?')} uses {name}, "
                f"new in Python {NEWER_THAN_310[name]}: the robot (JetPack 6) runs 3.10"
            )


def test_the_linters_target_python_310() -> None:
    text = (REPO / "pyproject.toml").read_text()
    assert 'target-version = "py310"' in text
    assert 'requires-python = ">=3.10' in text


def rclpy_uses() -> set[str]:
    """The rclpy names the robot's node modules import or call."""
    pytest.importorskip("rclpy")
    import rclpy.clock
    import rclpy.executors
    import rclpy.impl.rcutils_logger
    import rclpy.node
    import rclpy.publisher
    import rclpy.subscription
    import rclpy.time
    import rclpy.timer

    members: set[str] = set()
    for cls in (
        rclpy.node.Node,
        rclpy.publisher.Publisher,
        rclpy.subscription.Subscription,
        rclpy.timer.Timer,
        rclpy.impl.rcutils_logger.RcutilsLogger,
        rclpy.executors.SingleThreadedExecutor,
        rclpy.clock.Clock,
        rclpy.time.Time,
    ):
        members |= {n for n, _ in inspect.getmembers(cls) if not n.startswith("_")}
    # Our own functions and attributes are not rclpy's, whatever their names.
    ours: set[str] = set()
    for path in [*(REPO / "ros_nodes").glob("*.py"), *(REPO / "aisra").glob("*.py")]:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                ours.add(node.name)
            elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
                ours.add(node.attr)
    members -= ours - set(RCLPY_APIS)
    used: set[str] = set()
    for path in (REPO / "ros_nodes").glob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        imports_rclpy = False
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("rclpy"):
                imports_rclpy = True
                used |= {f"{node.module}.{a.name}" for a in node.names}
            elif isinstance(node, ast.Import) and any(a.name == "rclpy" for a in node.names):
                imports_rclpy = True
        if not imports_rclpy:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute):
                chain = _attribute_chain(node) or ""
                if chain.startswith("rclpy."):
                    used.add(chain)
                elif node.attr in members:
                    used.add(node.attr)
    return used


def test_every_rclpy_api_used_is_in_the_humble_table() -> None:
    unknown = sorted(rclpy_uses() - set(RCLPY_APIS))
    assert unknown == [], (
        f"rclpy APIs not yet checked against Humble: {unknown}; add each to RCLPY_APIS with the "
        "release that brought it, if Humble (rclpy 3.3) has it"
    )
