"""The ROS 2 side of AISRA: the inference node and what runs and tests it.

- ``aisra_node``: the rclpy node ``aisra_inference`` (console script ``aisra-node``).
- ``params``: its parameters and defaults (``config/aisra.yaml``); ``prediction``: the
  ``~/prediction`` message; ``stats``: the latency window of ``/diagnostics``.
- ``harness``: start the node in a subprocess and talk to it over DDS (tests, benchmarks, sim).
- ``package.xml``, ``setup.py``, ``setup.cfg``, ``resource/``, ``launch/``, ``config/``: the
  ament_python package ``aisra_ros`` for a colcon workspace on the robot.
"""
