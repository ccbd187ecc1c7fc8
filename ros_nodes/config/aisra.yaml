# Every parameter of the aisra_inference node, with its default.
# aisra-node --ros-args --params-file ros_nodes/config/aisra.yaml -p model_dir:=/path/to/model
# (a -p on the command line overrides this file). Units: m, rad, s, m/s, rad/s.
# Those marked (read-only) are fixed at start-up; the others, and velocities.<class>, can be
# changed while the node runs: ros2 param set /aisra_inference stop_distance 0.3
/**:
  ros__parameters:
    # directory holding model.onnx and model.json (required) (read-only)
    model_dir: ""
    # onnxruntime execution providers in order of preference (read-only)
    providers: ["CPUExecutionProvider"]
    # onnxruntime intra-op threads (0: onnxruntime's default) (read-only)
    intra_op_threads: 1
    # publish geometry_msgs/TwistStamped (stamped with the scan's stamp) (read-only)
    use_stamped: false
    # frame_id of a TwistStamped (read-only)
    frame_id: "base_link"
    # factor on every class's linear velocity
    linear_scale: 1.0
    # factor on every class's angular velocity
    angular_scale: 1.0
    # m; a valid return nearer than this in the front sector stops forward motion (measured from the laser; from the base origin when laser_x/laser_y are set)
    stop_distance: 0.2
    # rad; half-width of the front sector of the stop zone (0.5236 = 30°)
    stop_half_angle: 0.5235987755982988  # 30°
    # s without a scan before the watchdog publishes a zero velocity
    scan_timeout: 0.5
    # below this top probability the node stops or holds
    min_confidence: 0.0
    # 'stop' or 'hold' (the last command) below min_confidence
    low_confidence: "stop"
    # majority vote over the last N predictions (1: off)
    smoothing: 1
    # m/s; |linear| is clamped to this
    max_linear: 0.22
    # rad/s; |angular| is clamped to this
    max_angular: 2.84
    # drive from start-up (else wait for ~/enable) (read-only)
    start_enabled: true
    # s between /diagnostics messages (read-only)
    diagnostics_period: 1.0
    # Where the laser sits on the robot (see docs/node.md, "The laser's mounting"):
    # the robot's frame: model input and stop zone are in it (TF: base_frame -> scan frame) (read-only)
    base_frame: "base_link"
    # take the laser's mounting from TF when tf2_ros can be imported (else laser_*) (read-only)
    use_tf: true
    # rad; the laser's yaw in base_frame, CCW (1.5708: its 0 faces the robot's left) (read-only)
    laser_yaw: 0.0
    # m; the laser's offset ahead of the base origin (non-zero: returns reprojected) (read-only)
    laser_x: 0.0
    # m; the laser's offset to the left of the base origin (non-zero: returns reprojected) (read-only)
    laser_y: 0.0
    # the laser is mounted upside down (its scan is mirrored) (read-only)
    laser_upside_down: false
    # Per-class [linear, angular] overrides of model.json's velocities (doubles, live), e.g.:
    # velocities:
    #   forward: [0.15, 0.0]
    #   left: [0.0, 1.0]
