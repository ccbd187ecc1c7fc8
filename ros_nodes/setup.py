"""colcon's entry point for the ROS package ``aisra_ros`` (this folder, ament_python).

On a robot: put the AISRA repository under ``~/ros2_ws/src/`` and ``colcon build
--packages-select aisra_ros``. It installs the ``ros_nodes`` and ``aisra`` Python packages, the
executables ``aisra_node`` (``ros2 run aisra_ros aisra_node``) and ``aisra_lifecycle_node`` (the
managed variant), the launch file, the config and the RViz config (``rviz/aisra.rviz``).
On a desktop, ``pip install -e .`` at the repository root gives the same node as ``aisra-node``.
"""

from __future__ import annotations

from pathlib import Path

PACKAGE = "aisra_ros"
HERE = Path(__file__).resolve().parent
# (install folder, files relative to this folder)
DATA_FILES: list[tuple[str, list[str]]] = [
    ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
    (f"share/{PACKAGE}", ["package.xml"]),
    (f"share/{PACKAGE}/launch", ["launch/aisra.launch.py"]),
    (f"share/{PACKAGE}/config", ["config/aisra.yaml"]),
    (f"share/{PACKAGE}/rviz", ["rviz/aisra.rviz"]),  # rviz:=true, or rviz2 -d
    # robot presets (README, "Pick your robot's preset"): params files to pass after aisra.yaml
    (
        f"share/{PACKAGE}/config/presets",
        sorted(f"config/presets/{p.name}" for p in (HERE / "config" / "presets").glob("*.yaml")),
    ),
]


def main() -> None:
    from setuptools import setup

    root = HERE.parent
    aisra_dir = root / "aisra"
    setup(
        name=PACKAGE,
        version="0.1.0",
        packages=["ros_nodes", "aisra"],
        package_dir={"ros_nodes": str(HERE), "aisra": str(aisra_dir)},
        data_files=DATA_FILES,
        install_requires=["setuptools", "numpy", "onnxruntime"],
        zip_safe=True,
        maintainer="AISRA developers",
        description="ROS 2 node serving an AISRA ONNX driving policy",
        license="BSD-3-Clause",
        entry_points={
            "console_scripts": [
                "aisra_node = ros_nodes.aisra_node:main",
                "aisra_lifecycle_node = ros_nodes.lifecycle_node:main",
            ]
        },
    )


if __name__ == "__main__":
    main()
