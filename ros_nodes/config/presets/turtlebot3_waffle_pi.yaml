# TurtleBot3 Waffle Pi: 0.26 m/s and 1.82 rad/s (TurtleBot3 e-Manual); a 281 x 306 mm body,
# so a larger footprint and stop distances than the Burger's. The LDS sits behind the centre:
# keep TF (robot_state_publisher) running so the node measures from the base origin.
/**:
  ros__parameters:
    max_linear: 0.26
    max_angular: 1.82
    clearance_half_width: 0.245   # half the body's diagonal (0.208 m) + 0.035 m
    stop_distance: 0.32
    rear_stop_distance: 0.32
