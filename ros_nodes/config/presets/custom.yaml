# Your robot: copy this file, fill in your base's limits and size, and pass it after the
# shipped parameter file (the last file wins): --params-file aisra.yaml --params-file mine.yaml
# `aisra-node --help` lists every parameter; docs/reference/node.md explains them.
/**:
  ros__parameters:
    max_linear: 0.2               # m/s: at most your base's safe top speed
    max_angular: 1.5              # rad/s
    clearance_half_width: 0.165   # m: your footprint's radius + about 0.035 m
    stop_distance: 0.25           # m from the base origin: the radius + about 0.1 m
    rear_stop_distance: 0.25      # m: the same behind
    # laser_yaw: 0.0              # rad, only without TF and without a mounting in model.json
