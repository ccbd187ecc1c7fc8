"""The ROS 2 node ``aisra_inference`` and its colcon package ``aisra_ros``: what runs on the robot.

- ``aisra_node``: the rclpy node (console script ``aisra-node``).
- ``lifecycle_node``: the same node as a managed (lifecycle) node (``aisra-node-lifecycle``).
- ``markers``: ``~/markers``, the safety monitor's shapes as a MarkerArray for RViz.
- ``params``: its parameter table, checks and run-time rules (no rclpy here).
- ``interface``: the node's name and log/diagnostic names (no rclpy here).
- ``prediction``: the ``~/prediction`` message; ``stats``: the latency window of ``/diagnostics``.
- ``package.xml``, ``setup.py``, ``setup.cfg``, ``resource/``, ``launch/``, ``config/``,
  ``rviz/``: the ament_python package for a colcon workspace on the robot; it installs this
  package and ``aisra``.

May import: ``aisra``, the standard library, numpy, rclpy and the ROS message packages.
"""
