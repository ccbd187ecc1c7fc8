"""Plumbing to run and exercise the node off the robot: tests, the simulator, the benchmarks.

Not installed on the robot (the colcon package holds only ``ros_nodes`` and ``aisra``).

- ``process``: start ``aisra-node`` in its own process in a private ROS environment (no rclpy).
- ``client``: a small rclpy node that publishes scans and collects the node's answers (rclpy).
- ``synthetic``: synthetic laser scans, the one generator of tests and benchmarks (numpy).
- ``models``: the node's test model, fitted with aisra-train's pipeline (torch, via training).
- ``sector_model``: the hand-weighted test model committed under ``tests/fixtures/`` (writing it
  needs onnx; running it only onnxruntime).
- ``random_mlp``: an adaptable MLP with random weights, exported as aisra-train does (torch).
- ``launch_file``: a launch file run with stand-ins for ROS's ``launch``: what it asks for.

May import: ``aisra``, ``ros_nodes`` (its names, parameters and message formats), ``data_tools``
and ``training`` (``models`` and ``random_mlp`` only), numpy, onnx (``sector_model`` only,
lazily), and rclpy with the message packages (``client`` only).
"""
