"""The ROS 2 node ``aisra_inference`` and its colcon package ``aisra_ros``: what runs on the robot.

- ``aisra_node``: the rclpy node (console script ``aisra-node``).
- ``params``: its parameter table, checks and run-time rules (no rclpy here).
- ``interface``: the node's name and log/diagnostic names (no rclpy here).
- ``prediction``: the ``~/prediction`` message; ``stats``: the latency window of ``/diagnostics``.
- ``package.xml``, ``setup.py``, ``setup.cfg``, ``resource/``, ``launch/``, ``config/``: the
  ament_python package for a colcon workspace on the robot; it installs this package and ``aisra``.

May import: ``aisra``, the standard library, numpy, rclpy and the ROS message packages.
"""
