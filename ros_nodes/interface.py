"""The names by which the outside world finds the node (no rclpy here).

The node, the launch file's users, the test client and the simulator all need them; importing
this module costs nothing, so a process launcher can wait for :data:`READY_MESSAGE` without rclpy.
"""

from __future__ import annotations

NODE_NAME = "aisra_inference"
READY_MESSAGE = "aisra_inference ready"
DIAGNOSTIC_NAME = "aisra_inference: inference"
