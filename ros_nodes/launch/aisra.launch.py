"""Launch the AISRA inference node: ``ros2 launch aisra_ros aisra.launch.py model_dir:=DIR``.

Arguments: ``model_dir`` (required), ``params_file`` (default: this package's
config/aisra.yaml), ``use_stamped`` (true for a TurtleBot3 on Jazzy), ``scan_topic`` and
``cmd_vel_topic`` (remaps of ``scan`` and ``cmd_vel``), ``namespace``, ``use_sim_time`` (true
in a simulator that publishes ``/clock``: the watchdog then runs in simulated time), ``rviz``
(true: also open RViz with this package's rviz/aisra.rviz: scan, ~/markers, cmd_vel) and
``lifecycle`` (true: the managed node ``aisra_lifecycle_node`` instead, which waits
unconfigured for ``ros2 lifecycle set`` or Nav2's lifecycle manager).
"""

from __future__ import annotations

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

# share/aisra_ros/launch/ → share/aisra_ros/config/ and rviz/ (also right in the source tree).
SHARE = Path(__file__).resolve().parent.parent
DEFAULT_PARAMS = str(SHARE / "config" / "aisra.yaml")
RVIZ_CONFIG = str(SHARE / "rviz" / "aisra.rviz")


def generate_launch_description() -> LaunchDescription:
    args = {
        "model_dir": ("", "directory holding model.onnx and model.json"),
        "params_file": (DEFAULT_PARAMS, "YAML file of node parameters"),
        "use_stamped": ("false", "publish TwistStamped (TurtleBot3 on Jazzy: true)"),
        "scan_topic": ("scan", "LaserScan topic the node reads"),
        "cmd_vel_topic": ("cmd_vel", "velocity topic the node drives"),
        "namespace": ("", "namespace of the node"),
        "use_sim_time": ("false", "follow /clock (in a simulator)"),
        "rviz": ("false", "also open RViz with rviz/aisra.rviz"),
        "lifecycle": ("false", "run the lifecycle (managed) node instead"),
    }
    declared = [
        DeclareLaunchArgument(name, default_value=default, description=text)
        for name, (default, text) in args.items()
    ]
    lifecycle = LaunchConfiguration("lifecycle")
    # The same node either way: the plain one (the default) or the lifecycle one.
    nodes = [
        Node(
            package="aisra_ros",
            executable=executable,
            name="aisra_inference",
            namespace=LaunchConfiguration("namespace"),
            output="screen",
            parameters=[
                LaunchConfiguration("params_file"),
                {
                    "model_dir": LaunchConfiguration("model_dir"),
                    "use_stamped": ParameterValue(
                        LaunchConfiguration("use_stamped"), value_type=bool
                    ),
                    "use_sim_time": ParameterValue(
                        LaunchConfiguration("use_sim_time"), value_type=bool
                    ),
                },
            ],
            remappings=[
                ("scan", LaunchConfiguration("scan_topic")),
                ("cmd_vel", LaunchConfiguration("cmd_vel_topic")),
            ],
            condition=condition,
        )
        for executable, condition in (
            ("aisra_node", UnlessCondition(lifecycle)),
            ("aisra_lifecycle_node", IfCondition(lifecycle)),
        )
    ]
    rviz = Node(
        package="rviz2",
        executable="rviz2",
        name="rviz2",
        arguments=["-d", RVIZ_CONFIG],
        parameters=[
            {"use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)}
        ],
        condition=IfCondition(LaunchConfiguration("rviz")),
    )
    return LaunchDescription([*declared, *nodes, rviz])
