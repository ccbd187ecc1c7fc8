# TurtleBot3 Burger: the node's defaults are this robot's (LDS-01 facing forward, 0.105 m
# footprint radius, 0.22 m/s and 2.84 rad/s from the TurtleBot3 e-Manual).
#   ros2 launch aisra_ros aisra.launch.py model_dir:=... params_file:=.../presets/turtlebot3_burger.yaml
/**:
  ros__parameters:
    max_linear: 0.22
    max_angular: 2.84
    clearance_half_width: 0.14    # footprint radius 0.105 m + 0.035 m
    stop_distance: 0.2
    rear_stop_distance: 0.2
