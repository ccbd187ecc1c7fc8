# A Create- or Neato-class round base (about 0.33 m across, laser near the centre; a Neato's
# faces backwards: yaw 3.1416, from TF or model.json, else set laser_yaw). Conservative caps.
/**:
  ros__parameters:
    max_linear: 0.25
    max_angular: 1.5
    clearance_half_width: 0.20    # radius ~0.165 m + 0.035 m
    stop_distance: 0.27
    rear_stop_distance: 0.27
