"""Every import points down a layer: the rules that each package's ``__init__`` docstring states.

Every ``import`` and ``from … import`` in every module is parsed, including those inside
functions and under ``TYPE_CHECKING`` (a lazy import is still an arrow), and checked against
:data:`LAYERS`: which of the project's packages a package may import, and which third-party
distributions. The standard library is always allowed. ``studies`` (the measurements behind the
docs) may import anything, and no other package may import it.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PRODUCT = ("aisra", "ros_nodes", "data_tools", "training", "harness", "sim", "benchmarks")
PROJECT = (*PRODUCT, "studies")
ANY_LIBRARY = None  # a package whose rule allows every installed library
ROS = {
    "rclpy",
    "rcl_interfaces",
    "builtin_interfaces",
    "sensor_msgs",
    "geometry_msgs",
    "std_srvs",
    "std_msgs",
    "diagnostic_msgs",
    "nav_msgs",
    "visualization_msgs",  # ros_nodes/markers.py
    "lifecycle_msgs",  # ros_nodes/lifecycle_node.py
    "rosgraph_msgs",
    "tf2_ros",  # optional (ROS from apt): ros_nodes/frames.py imports it lazily
}
DESKTOP = {
    "numpy",
    "pandas",
    "pyarrow",
    "rosbags",
    "sklearn",
    "scipy",
    "tqdm",
    "yaml",
    "onnxruntime",
}
TRAINING_LIBS = {"torch", "onnx", "onnxscript", "joblib", "dask", "distributed", "matplotlib"}

# package: (project packages it may import, third-party top-level modules it may import)
LAYERS: dict[str, tuple[set[str], set[str] | None]] = {
    "aisra": (set(), {"numpy", "onnxruntime"}),
    "ros_nodes": ({"aisra"}, {"numpy", "onnxruntime", "setuptools", "launch", "launch_ros"} | ROS),
    "data_tools": ({"aisra"}, DESKTOP),
    "training": ({"aisra", "data_tools"}, DESKTOP | TRAINING_LIBS),
    "harness": (
        {"aisra", "ros_nodes", "data_tools", "training"},
        {"numpy", "torch", "onnx"} | ROS,
    ),
    "sim": (
        {"aisra", "ros_nodes", "data_tools", "training", "harness"},
        DESKTOP | {"PIL", "matplotlib", "joblib", "dask", "distributed"},
    ),
    "benchmarks": (set(PRODUCT) - {"benchmarks"}, DESKTOP | TRAINING_LIBS | ROS | {"psutil"}),
    "studies": (set(PRODUCT), ANY_LIBRARY),
}
# Within a package, modules that must stay lighter than the package's rule.
NO_RCLPY = ("ros_nodes/params.py", "ros_nodes/interface.py", "ros_nodes/stats.py")


def imported_modules(path: Path) -> list[tuple[int, str]]:
    """``(line, top-level module)`` of every absolute import in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name.split(".")[0]) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module.split(".")[0]))
    return found


def modules_of(package: str) -> list[Path]:
    return sorted((REPO / package).rglob("*.py"))


def violations(package: str) -> list[str]:
    own, third_party = LAYERS[package]
    allowed = own | (third_party or set()) | {package, "__future__"}
    bad = []
    for path in modules_of(package):
        for line, top in imported_modules(path):
            if top in sys.stdlib_module_names or top in allowed:
                continue
            if third_party is ANY_LIBRARY and top not in PROJECT:
                continue
            kind = "project package" if top in PROJECT else "library"
            bad.append(f"{path.relative_to(REPO)}:{line} imports {kind} {top!r}")
    return bad


@pytest.mark.parametrize("package", sorted(LAYERS))
def test_imports_point_down(package: str) -> None:
    assert modules_of(package), f"no modules found in {package}/"
    assert violations(package) == []


@pytest.mark.parametrize("package", PRODUCT)
def test_the_product_never_imports_studies(package: str) -> None:
    """``studies`` is research: the product runs without it (the ``sim`` extra installs it)."""
    assert "studies" not in LAYERS[package][0]
    hits = [
        f"{path.relative_to(REPO)}:{line}"
        for path in modules_of(package)
        for line, top in imported_modules(path)
        if top == "studies"
    ]
    assert hits == [], f"{package} imports studies at {hits}"


def test_every_project_package_has_a_rule() -> None:
    packages = {p.parent.name for p in REPO.glob("*/__init__.py")}
    assert packages - {"tests"} == set(LAYERS)


def test_every_package_says_what_it_may_import() -> None:
    for package in LAYERS:
        doc = ast.get_docstring(ast.parse((REPO / package / "__init__.py").read_text()))
        assert doc and "May import" in doc, f"{package}/__init__.py must say what it may import"


@pytest.mark.parametrize("module", NO_RCLPY)
def test_light_node_modules_need_no_rclpy(module: str) -> None:
    tops = {top for _, top in imported_modules(REPO / module)}
    assert not tops & ROS, f"{module} imports {sorted(tops & ROS)}"


def test_process_launcher_needs_no_rclpy() -> None:
    tops = {top for _, top in imported_modules(REPO / "harness" / "process.py")}
    assert not tops & ROS


def test_the_checker_sees_lazy_and_upward_imports(tmp_path: Path) -> None:
    """The parser must catch an import hidden in a function and one under TYPE_CHECKING."""
    src = tmp_path / "m.py"
    src.write_text(
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    import pandas\n"
        "def f():\n    from training.cli import main\n    return main\n"
        "def g():\n    import studies.forward_eval\n"
    )
    tops = [top for _, top in imported_modules(src)]
    assert "pandas" in tops and "training" in tops and "studies" in tops
