"""The robot's code stays within Python 3.10 and the rclpy that ROS 2 Humble has (JetPack 6).

Humble cannot be installed here (it is not on the package index), so: every module that goes to
the robot parses with Python 3.10's grammar and uses no standard-library name newer than 3.10;
the rclpy APIs it uses are :data:`RCLPY_APIS`, each with the release that brought it (Humble,
rclpy 3.3, or earlier) and where that was checked; a use not in that table fails here until
someone has checked it against Humble and added it. An API newer than Humble
(:data:`NEWER_THAN_HUMBLE`: the events executor) may only be imported inside a function under
``except ImportError``, so that on Humble only the option that needs it is refused. The robot
venv ``jazzy-3.10`` of ``test_robot_envs.py`` runs the installed node and its tests on a real
Python 3.10 as well.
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

# Every rclpy API the node uses, the ROS 2 release that brought it (Humble is rclpy 3.3), and
# how that was checked (December 2026, docs/reference/node.md "The rclpy APIs the node uses"):
#   CL  rclpy's CHANGELOG.rst (ros2/rclpy, as stored: the Jazzy branch's, 0.5.0 to 7.1.9; rclpy
#       versions: Bouncy 0.5, Crystal 0.6, Dashing 0.7, Eloquent 0.8, Foxy 0.9/1.0, Galactic
#       1.1-1.9 (Rolling releases after Foxy), Humble 2.0-3.3 (Rolling releases after Galactic)),
#       the entry that brought it;
#   GD  the Galactic API pages on docs.ros2.org (what Galactic had, or lacked);
#   <CL older than the changelog's first entry (0.5.0, Bouncy): at least Bouncy, so in Humble.
RCLPY_APIS = {
    "rclpy.init": "Ardent (<CL); signal_handler_options: Humble (CL 3.1.0, #830 Handle sigterm)",
    "rclpy.ok": "Ardent (<CL)",
    "rclpy.try_shutdown": "Galactic (GD lists it; CL 3.2.0 #868 aligns it with shutdown())",
    "rclpy.logging": "Bouncy (<CL: 0.5.0 already changes its logger names)",
    "rclpy.logging.get_logger": "Bouncy (<CL)",
    "rclpy.duration.Duration": "Crystal (CL 0.6.0, #209 Time, Duration, Clock)",
    "rclpy.exceptions.ParameterException": "Dashing or later, in Humble (not pinned)",
    "rclpy.executors.Executor": "Ardent (<CL)",
    "rclpy.executors.ExternalShutdownException": "Galactic (CL 1.1.0 #574, backported to Foxy)",
    "rclpy.executors.SingleThreadedExecutor": "Ardent (<CL)",
    "rclpy.node.Node": "Ardent (<CL)",
    "rclpy.parameter.Parameter": (
        "Crystal (CL 0.6.0 #214); declaring by Parameter.Type alone: Humble (CL 3.0.0, #798)"
    ),
    "rclpy.qos.qos_profile_sensor_data": "Ardent (<CL)",
    "rclpy.serialization.serialize_message": "Foxy (CL 0.9.0, #495 wrappers for RMW serialize)",
    "rclpy.serialization.deserialize_message": "Foxy (CL 0.9.0, #495, with serialize_message)",
    "rclpy.signals.SignalHandlerOptions": "Humble (CL 3.1.0, #830 Handle sigterm, #814)",
    "rclpy.time.Time": "Crystal (CL 0.6.0, #209)",
    # the managed node (ros_nodes.lifecycle_node): rclpy's lifecycle module came with Humble
    "rclpy.lifecycle.Node": "Humble (rclpy 3.x lifecycle module; not pinned to an entry)",
    "rclpy.lifecycle.LifecycleState": "Humble (with rclpy.lifecycle.Node; not pinned)",
    "rclpy.lifecycle.TransitionCallbackReturn": "Humble (with rclpy.lifecycle.Node; not pinned)",
    # Methods and properties on the node, its publishers, subscriptions, timers, loggers, clock
    "add_on_set_parameters_callback": "Foxy (CL 0.9.0, #457 multiple on-set callbacks)",
    "create_publisher": "Ardent (<CL)",
    "create_subscription": "Ardent (<CL)",
    "create_service": "Ardent (<CL)",
    "create_timer": "Ardent (<CL)",
    "declare_parameter": "Dashing (CL 0.7.1, #325 parameter API)",
    "destroy_node": "Ardent (<CL)",
    "get_clock": "Crystal (CL 0.6.0, #209)",
    "get_logger": "Bouncy (<CL)",
    "get_parameter_or": "Crystal or later, in Humble (not pinned)",
    "get_subscription_count": "Eloquent (CL 0.8.0, #429)",
    "publish": "Ardent (<CL); of a serialised message (bytes): Foxy (CL 0.9.0, #509)",
    "reset": "Ardent (<CL; Timer.reset)",
    "spin_once": "Ardent (<CL)",
    "timer_period_ns": "Bouncy (settable in the pre-Crystal timer.py)",
    "topic_name": "Galactic (CL 1.1.0, #568 and #571; GD lists it)",
    "wait_for_all_acked": "Humble (CL 3.1.0, #793; GD's Publisher has none)",
    "add_node": "Ardent (<CL)",
    "remove_node": "Bouncy (<CL; CL 0.6.0 #217 fixes it)",
    "shutdown": "Bouncy (<CL; Executor.shutdown, CL 0.7.0 #309 wakes on it)",
    "now": "Crystal (CL 0.6.0, #209)",
    "to_msg": "Crystal (CL 0.6.0, #209)",
    "info": "Bouncy (<CL)",
    "warning": "Dashing (CL 0.7.0, #284 RcutilsLogger.warning; warn before)",
    "error": "Bouncy (<CL)",
    "fatal": "Bouncy (<CL)",
}

# rclpy APIs newer than Humble that the node uses only when asked to, each imported inside a
# function under ``except ImportError`` (so Humble runs the node, and says why it cannot do that).
NEWER_THAN_HUMBLE = {
    "rclpy.experimental.EventsExecutor": (
        "Jazzy (CL 7.1.4, #1435, backport of #1389) and Kilted: only for executor:=events"
    ),
}

# Node methods newer than Humble that the node calls only under ``if hasattr(self, name)``, so
# that on Humble it runs without the convenience they bring.
GUARDED_METHODS = {
    "add_pre_set_parameters_callback": (
        "Iron or later (not pinned; Humble's Node has only add_on_set_parameters_callback): "
        "widens an integer given for a double at run time; Humble refuses it as before"
    ),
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
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                ours.add(node.target.id)  # a dataclass field (NodeSettings.executor)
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
    unknown = sorted(rclpy_uses() - set(RCLPY_APIS) - set(NEWER_THAN_HUMBLE) - set(GUARDED_METHODS))
    assert unknown == [], (
        f"rclpy APIs not yet checked against Humble: {unknown}; add each to RCLPY_APIS with the "
        "release that brought it, if Humble (rclpy 3.3) has it"
    )


def _guarded_imports(tree: ast.AST) -> dict[str, bool]:
    """Each ``from rclpy... import name`` in ``tree``: whether a function imports it under a
    ``try`` that catches ImportError."""
    found: dict[str, bool] = {}

    def visit(node: ast.AST, in_function: bool, guarded: bool) -> None:
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("rclpy"):
            for a in node.names:
                name = f"{node.module}.{a.name}"
                found[name] = found.get(name, True) and in_function and guarded
        in_function = in_function or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
        if isinstance(node, ast.Try):
            types = [h.type for h in node.handlers if h.type is not None]
            catches = {n.id for t in types for n in ast.walk(t) if isinstance(n, ast.Name)}
            ok = bool(catches & {"ImportError", "ModuleNotFoundError"})
            for stmt in node.body:
                visit(stmt, in_function, guarded or ok)
            others: list[ast.AST] = [*node.handlers, *node.orelse, *node.finalbody]
            for other in others:
                visit(other, in_function, guarded)
            return
        for child in ast.iter_child_nodes(node):
            visit(child, in_function, guarded)

    visit(tree, False, False)
    return found


def test_apis_newer_than_humble_are_imported_only_when_asked_for() -> None:
    imports: dict[str, bool] = {}
    for path in (REPO / "ros_nodes").glob("*.py"):
        for name, guarded in _guarded_imports(ast.parse(path.read_text(encoding="utf-8"))).items():
            imports[name] = imports.get(name, True) and guarded
    for name in NEWER_THAN_HUMBLE:
        assert name in imports, f"{name} is listed but no longer imported: drop it"
        assert imports[name], f"{name} must be imported in a function under except ImportError"


def _hasattr_guarded_calls(tree: ast.AST, name: str) -> list[bool]:
    """Each call of ``.name(...)`` in ``tree``: whether it sits in ``if hasattr(..., "name")``."""
    found: list[bool] = []

    def visit(node: ast.AST, guarded: bool) -> None:
        call = isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
        if call and node.func.attr == name:  # type: ignore[attr-defined]
            found.append(guarded)
        if isinstance(node, ast.If):
            test = node.test
            checks = (
                isinstance(test, ast.Call)
                and isinstance(test.func, ast.Name)
                and test.func.id == "hasattr"
                and len(test.args) == 2
                and isinstance(test.args[1], ast.Constant)
                and test.args[1].value == name
            )
            for stmt in node.body:
                visit(stmt, guarded or checks)
            for stmt in node.orelse:
                visit(stmt, guarded)
            return
        for child in ast.iter_child_nodes(node):
            visit(child, guarded)

    visit(tree, False)
    return found


@pytest.mark.parametrize("name", GUARDED_METHODS)
def test_methods_newer_than_humble_are_called_only_where_they_exist(name: str) -> None:
    calls = [
        guarded
        for path in (REPO / "ros_nodes").glob("*.py")
        for guarded in _hasattr_guarded_calls(ast.parse(path.read_text(encoding="utf-8")), name)
    ]
    assert calls, f"{name} is listed but no longer called: drop it"
    assert all(calls), f"{name} must be called only under `if hasattr(node, {name!r})`"
