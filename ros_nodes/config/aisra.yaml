# Every parameter of the aisra_inference node, with its default. Generated from the
# settings schema (aisra/settings.py) by scripts/generate_settings.py: do not edit.
#   aisra-node --ros-args --params-file aisra.yaml -p model_dir:=/path/to/model
# ROS applies the parameter sources in the order given, the last one winning: a
# -p after --params-file overrides the file. Those marked (read-only) are fixed at
# start-up; the others, and velocities.<class>, can change while the node runs:
#   ros2 param set /aisra_inference stop_distance 0.3
/**:
  ros__parameters:
    # -- model
    # directory holding model.onnx and model.json (required) (read-only)
    # model_dir: (required: -p model_dir:=...)
    # onnxruntime execution providers in order of preference (read-only)
    providers: ["CPUExecutionProvider"]
    # onnxruntime intra-op threads (0: onnxruntime's default) (read-only)
    intra_op_threads: 1
    # -- safety
    # m; a valid return nearer than this in the front sector stops forward motion (measured from the laser; from the base origin when laser_x/laser_y are set)
    stop_distance: 0.2
    # rad; half-width of the front sector of the stop zone (0.5236 = 30°)
    stop_half_angle: 0.5235987755982988
    # m; a valid return nearer than this in the rear sector stops backward motion (0: no rear check)
    rear_stop_distance: 0.2
    # rad; half-width of the rear sector, around straight behind
    rear_half_angle: 0.5235987755982988
    # a mostly invalid stop sector: 'free' (drive on), 'slow' (scale forward speed by front_blind_scale) or 'stop' (no forward motion)
    front_blind: "free"
    # share of the stop sector's beams that must be invalid for the front to count as blind
    front_blind_share: 0.8
    # front_blind 'slow': factor on forward speed while the front is blind
    front_blind_scale: 0.5
    # consecutive blind scans before front_blind acts
    front_blind_scans: 1
    # m; travel swept along the command: forward motion stops when the footprint would meet a valid return, current or remembered (0: off)
    clearance_distance: 0.1
    # m; the swept footprint's radius (the robot's plus a margin: a Burger's 0.105 m + 0.035 m)
    clearance_half_width: 0.14
    # s; how long a valid return is remembered for the clearance sweep, moved by the commands sent
    clearance_memory: 0.4
    # rad/s; a command the clearance check or the stop zone blocks that does not turn turns in place away from what blocks it (0: it stands)
    clearance_turn: 1.0
    # s; time ahead the clearance check also looks at returns that move between scans (walkers), each where it will be (0: off)
    approach_time: 1.0
    # m/s; |linear| is clamped to this
    max_linear: 0.22
    # rad/s; |angular| is clamped to this
    max_angular: 2.84
    # -- behaviour
    # below this top probability the node stops or repeats its last command
    min_confidence: 0.0
    # below min_confidence: 'stop', or 'last' (repeat the last command)
    low_confidence: "stop"
    # majority vote over the last N predictions (1: off)
    smoothing: 1
    # scans; scans after a turn on the spot within which a turn on the spot the other way is turned round (0: off)
    turn_hold: 5
    # scans; scans in fewer than a fifth of which the robot went forward, after which it turns to the most open heading and drives on (0: off)
    recovery_scans: 40
    # -- velocity
    # factor on every class's linear velocity
    linear_scale: 1.0
    # factor on every class's angular velocity
    angular_scale: 1.0
    # -- node
    # publish geometry_msgs/TwistStamped (stamped with the scan's stamp) (read-only)
    use_stamped: false
    # frame_id of a TwistStamped (read-only)
    frame_id: "base_link"
    # s; without a scan for this long the watchdog publishes a zero velocity
    scan_timeout: 0.5
    # drive from start-up (else wait for ~/enable) (read-only)
    start_enabled: true
    # s; between /diagnostics messages (read-only)
    diagnostics_period: 1.0
    # rclpy executor: 'single' (SingleThreadedExecutor) or 'events' (rclpy.experimental.EventsExecutor: Jazzy's rclpy >= 7.1.4, Kilted) (read-only)
    executor: "single"
    # Hz; ~/markers (visualization_msgs/MarkerArray for RViz: stop sector, swept footprint, remembered returns, rear sector, class) at most this often, by scan stamp, while subscribed (0: off)
    markers_rate: 5.0
    # -- mounting
    # the robot's frame: model input and stop zone are in it (TF: base_frame -> scan frame) (read-only)
    base_frame: "base_link"
    # take the laser's mounting from TF when tf2_ros can be imported (else laser_*) (read-only)
    use_tf: true
    # rad; the laser's yaw in base_frame, CCW (1.5708: its 0 faces the robot's left) (read-only)
    # laser_yaw: 0.0  (without TF: overrides model.json)
    # m; the laser's offset ahead of the base origin (non-zero: returns reprojected) (read-only)
    # laser_x: 0.0  (without TF: overrides model.json)
    # m; the laser's offset to the left of the base origin (non-zero: returns reprojected) (read-only)
    # laser_y: 0.0  (without TF: overrides model.json)
    # the laser is mounted upside down (its scan is mirrored) (read-only)
    # laser_upside_down: false  (without TF: overrides model.json)
    # -- ride-through
    # ride through scan dropouts on predicted scans: 'off' (the watchdog alone) or 'rigid' (the last scan moved by the commands sent; beams from model.json, range_max from the scans, the scan period measured from them) (read-only)
    forward_model: "off"
    # s; at most this much driving on predicted scans per dropout, then stop (hard bound) (read-only)
    ride_through_horizon: 1.0
    # factor on both velocities while driving on predicted scans (read-only)
    ride_through_speed_scale: 0.5
    # -- teleop
    # the person's Twist (TwistStamped with teleop_stamped) while they drive; '' = none (read-only)
    teleop_topic: "teleop_cmd_vel"
    # teleop_topic carries TwistStamped (read-only)
    teleop_stamped: false
    # sensor_msgs/Joy topic (e.g. 'joy') for joystick teleop; '' = none (read-only)
    joy_topic: ""
    # index of the Joy button that must be held while the person drives
    joy_deadman_button: 0
    # Joy axis for linear.x (1.0: max_linear)
    joy_axis_linear: 1
    # Joy axis for angular.z (1.0: max_angular)
    joy_axis_angular: 0
    # s; after the person's last command they still drive (the model is overridden)
    teleop_timeout: 0.5
    # publish the person's command on cmd_vel (false: a twist_mux does; stay silent)
    teleop_forward: true
    # -- adapt
    # learn the readout from the person's commands (RLS; ~/adapt)
    adapt: false
    # RLS forgetting factor λ; remembers about 1/(1-λ) corrections (1.0: never forgets)
    adapt_forgetting: 1.0
    # RLS P0 = I/alpha: larger keeps the readout nearer the exported one (read-only)
    adapt_alpha: 1.0
    # comma-separated classes that may be learned ('' = all)
    adapt_classes: ""
    # refuse updates taking the drift beyond this: |R(W - W_exported)| / |R W_exported| on the rehearsal scans R, else |W - W_exported| / |W_exported| (.inf: no cap)
    adapt_max_drift: 1.0
    # rehearsal scans (rehearsal.npz beside the model) replayed into RLS per correction, their targets the exported readout's (0: none) (read-only)
    adapt_replay: 1
    # corrections per acceptance test: the block is undone unless it explains them better and keeps the rehearsal scans' classes within adapt_tolerance (0: keep every update) (read-only)
    adapt_accept_every: 0
    # share of the rehearsal scans whose exported class one accepted block may change (read-only)
    adapt_tolerance: 0.02
    # where ~/save writes the adapted model ('' = <model_dir>-adapted-<UTC time>)
    adapt_save_dir: ""
    # velocities.<class>: [linear, angular] replaces model.json's (live), e.g.
    # velocities.forward: [0.15, 0.0]
