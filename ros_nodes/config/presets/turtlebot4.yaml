# TurtleBot 4 (iRobot Create 3 base, 0.342 m across; RPLIDAR A1 yawed +90 degrees in TF):
# a 0.3 m/s cap under the Create 3's 0.306 m/s top speed, 1.9 rad/s. The mounting comes from TF
# or from model.json; without either, add laser_yaw: 1.5708.
/**:
  ros__parameters:
    max_linear: 0.3
    max_angular: 1.9
    clearance_half_width: 0.205   # radius 0.171 m + 0.035 m
    stop_distance: 0.28
    rear_stop_distance: 0.28
