# Parameters of the tractor_trailer_ros nodes: every parameter of every node, at its default.
# A ROS 2 params file, SI units (REP-103). The schema in tractor_trailer_ros/core/parameters.py is
# the single source of names, defaults, units, ranges and which node takes what;
# test/test_parameters.py fails when this file and the schema disagree. Load with
#   ros2 run tractor_trailer_ros <node> --ros-args --params-file config/tractor_trailer.yaml
# `simulate` and `demo` read the same file. '*' marks what may change at run time
# (`ros2 param set`); everything else is read-only once the node runs. The paper gives no hitch
# length, control rate or speed limit: the values below are this package's choices (README).
/**:
  ros__parameters:
    hitch_length: 0.5             # * d = |PK| (m), on-axle hitch; controller, plant, trajectory
    hitch_lengths: []             # a tugger train: d_1 ... d_N (m), e.g. [0.5, 0.5] (tugger.yaml)
    hitch_offsets: []             # each hitch a_i (m) behind the previous axle ([] = on-axle)
    frame_id: odom                # fixed frame of odometry and plan (REP-105)
    cmd_stamped: false            # cmd_vel as TwistStamped (diff_drive_controller in Jazzy)
    hitch_joint: hitch_joint      # joint_states name of the hitch angle phi - theta (rad)
    trailer_frame_id: trailer_link  # the trailer's frame (K): plant's odometry/TF, controller's TF
    # the drive: the plant simulates it, the controller respects it (0 = ideal)
    accel_limit: 0.0              # * |dv/dt| limit (m/s^2), diff_drive's linear.x.max_acceleration
    angular_accel_limit: 0.0      # * |domega/dt| limit (rad/s^2), angular.z.max_acceleration
    drive_lag: 0.0                # * first-order drive lag (s)
    # the limits: the controller respects them, the trajectory publisher plans routes within
    omega_max: 1.0                # * |omega| limit (rad/s), the paper's
    v_max: 3.0                    # * |v| limit (m/s); the paper's S-curve peaks at 2.37 m/s
    hitch_limit: 1.4835298641951802  # * never command |phi - theta| beyond (rad) = 85 deg

/**/flatness_controller:
  ros__parameters:
    controller: flat              # paper | flat | optimal | mpc
    control_rate: 100.0           # (Hz)
    paper_poles: [-40.0, -40.0]   # * error poles of the paper's law, eq. (4) (1/s)
    flat_poles: [-6.0, -6.0, -6.0]  # * error poles of the exact flat tracker (1/s)
    train_pole: -1.5              # * a train's flat law: its N + 2 poles (1/s, < 0)
    v_eps: 0.05                   # * speed below which 1/v is regularised (m/s)
    low_speed_fade: false         # * below v_eps fade the steering out (no turning on the spot)
    filter_time_constant: 0.0     # * odometry observer (s); 0 = each measurement as it is
    fit_plan: false               # slow a plan beyond the limits until it fits
    late_start_tolerance: 0.5     # a plan this late (s) for its start, at rest: starts on arrival
    goal_tolerance: 0.05          # * after the plan, drive on until this close to the goal (m)
    finish_timeout: 30.0          # * ... or stop with an ERROR this long after the plan (s)
    input_timeout: 0.2            # * inputs older than this (steady clock) give zero (s)
    jackknife_limit: 1.53588974175501  # * |phi - theta| beyond: zero, ERROR (rad) = 88 deg
    heading_source: tractor_odom  # tractor_odom | joint_states
    trailer_pose_source: trailer_odom  # trailer_odom | tractor_and_hitch
    predict_latency: true         # * predict the state from its stamp to now (model (1))
    diagnostics_rate: 2.0         # (Hz)
    max_plan_knots: 200000        # a reference/trajectory with more points is refused at once
    plan_in_background: true      # 'optimal', 'mpc': solve in a thread (false: lock-step sim time)
    plan_receiver: process        # process | node (process: a 10^5-knot plan stalls no step)
    mpc_horizon: 3.0              # 'mpc': the span it optimises ahead (s)
    mpc_period: 0.05              # * 'mpc': re-solved this often (s)
    mpc_step: 0.05                # 'mpc': interval of its decisions (s, whole control periods)
    mpc_solver: fatrop            # 'mpc': fatrop | ipopt | sqp-qrqp | rti-qrqp (bench/mpc.py)
    mpc_jit: false                # 'mpc': compile it with gcc (once, ~1 min; cached): ~3x faster
    base_frame_id: base_link      # the tractor's frame: TwistStamped commands, TF poses
    pose_source: odometry         # odometry | tf (a robot that publishes only /tf)
    trigger: timer                # timer (control_rate) | odometry (a command per fresh odometry set)
    visualization_rate: 5.0       # MarkerArray on visualization for RViz / Foxglove (Hz); 0 = off
    use_realtime_priority: false  # SCHED_FIFO 90 for the node's threads (CAP_SYS_NICE)

/**/plant_simulator:
  ros__parameters:
    cmd_timeout: 0.5              # cmd_vel older than this stops the simulated tractor (s)
    initial_state: [0.0, 0.0, 0.0, 0.0]  # [x, y, phi, theta] (m, m, rad, rad): the paper's q(0)
    integration_step: 0.001       # RK4 step (s)
    publish_rate: 100.0           # odometry rate (Hz)
    publish_clock: false          # own simulated time: publish /clock
    real_time_factor: 1.0         # with publish_clock: sim s per wall s; 0 = lock-step
    lockstep_timeout: 0.05        # lock-step: advance anyway after this wall time (s)
    tractor_frame_id: base_link   # child frame of tractor/odom
    publish_tf: true              # odom -> base_link, odom -> trailer_link on /tf
    # sensors (0 = ideal; config/realistic.yaml and config/stress.yaml set them)
    odom_noise_xy: 0.0            # noise on published x, y (m, standard deviation)
    odom_noise_yaw: 0.0           # noise on published phi, theta (rad)
    hitch_noise: 0.0              # noise on the hitch angle in joint_states (rad)
    odom_delay: 0.0               # publish odometry this late, stamped when measured (s)
    true_hitch_length: 0.0        # the simulated trailer's real d (m; 0 = hitch_length)
    odom_rate: 0.0                # odometry measured at this rate (Hz; 0 = every step)
    heading_bias: 0.0             # constant error on the reported trailer heading (rad)
    speed_scale: 1.0              # true speed / the drive's (a wheel radius off: 1.01)
    noise_seed: 0                 # reproducible noise

/**/trajectory_publisher:
  ros__parameters:
    start: [0.0, 0.0]             # trailer start (m, in frame_id)
    goal: [5.0, 15.0]             # trailer goal (m): the paper's 0 -> 5 m, y = 3 x
    duration: 10.0                # t_f (s): the paper's coefficients imply 10 s (erratum 1)
    reverse: false                # back the trailer along the segment
    start_delay: 0.0              # delay after the start trigger (s)
    start_on_odom: true           # trigger: the first message on start_topic (else node start)
    start_topic: trailer/odom     # nav_msgs/Odometry
    controller_node: flatness_controller  # a plan starts once it subscribes ('' = at once)
    sample_rate: 100.0            # knots per second in reference/trajectory (Hz)
    reference_rate: 100.0         # rate of reference/odom (Hz)
    route_file: ''                # a route file (README: routes) instead of the S-curve; '' = none
    path_topic: ''                # nav_msgs/Path topic to plan from (e.g. plan, Nav2's); '' = off
    path_direction: forward       # forward | reverse along a received path
    corner_radius: 1.0            # radius of a route's corner blends (m)
    path_tolerance: 0.08          # a route's path may deviate this much from its points (m)
    child_frame_id: trailer_reference  # child frame of reference/odom
    replan_lead: 0.3              # a path while a plan runs is joined this far ahead of now (s)
    max_path_length: 2000.0       # longer paths and routes are refused (m)
    max_plan_duration: 1800.0     # longer plans are refused (s)
    max_start_offset: 5.0         # a path farther than this from the trailer is refused (m)

/**/recorder:
  ros__parameters:
    topics: [trailer/odom, tractor/odom, joint_states, cmd_vel, reference/trajectory,
             reference/active, reference/odom, reference/path, diagnostics]  # relative: resolve in the namespace
    topic_types: ['']             # optional 'topic:pkg/msg/Type'; others from the graph
    output_dir: bags              # each run gets a new bag directory under it
    bag_name: ''                  # '' = <prefix>_<date>_<time>
    prefix: run
    split_size: 0                 # new bag file after this many bytes (0: never)
    split_duration: 0.0           # new bag file after this long (s; 0: never)
    flush_period: 1.0             # flush to disk this often (s, wall clock)
    queue_size: 1000              # subscription depth per topic (messages)
    discovery_period: 0.2         # look for untyped topics this often (s)

# The Nav2 controller_server drop-in (trailer_controller_server, node name controller_server):
# it reads the flatness_controller section above first (the same law and tuning; presets
# apply), then this one; Nav2's names and defaults for Nav2's parameters (doc/nav2.md).
/**/controller_server:
  ros__parameters:
    path_direction: forward       # forward | reverse along each follow_path path
    corner_radius: 1.0            # radius of the corner blends of a path (m)
    path_tolerance: 0.08          # a path's plan may deviate this much from its poses (m)
    sample_rate: 100.0            # knots per second of the plan tracked (Hz)
    replan_lead: 0.3              # a pre-empting path is joined this far ahead of now (s)
    max_path_length: 2000.0       # longer paths are refused, INVALID_PATH (m)
    max_plan_duration: 1800.0     # longer plans are refused, INVALID_PATH (s)
    max_start_offset: 5.0         # a path farther than this from the trailer: INVALID_PATH (m)
    controller_plugins: [FollowPath]              # accepted controller_id values
    goal_checker_plugins: [goal_checker]          # accepted goal_checker_id values
    progress_checker_plugins: [progress_checker]  # accepted progress_checker_id values
    required_movement_radius: 0.5 # * progress: move this far ... (m)
    movement_time_allowance: 10.0 # * ... within this long, else FAILED_TO_MAKE_PROGRESS (s)
    failure_tolerance: 0.0        # * invalid control tolerated this long (s; 0 none, -1 always)
    speed_limit_topic: speed_limit  # nav2_msgs/SpeedLimit
    publish_zero_velocity: true   # * a zero command at every goal's end
    enable_stamped_cmd_vel: false # Nav2's name for cmd_stamped (TwistStamped)
    footprint_topics: [local_costmap/footprint, global_costmap/footprint]  # Polygon, base frame
    footprint_rate: 10.0          # footprints per second (Hz; 0 = off)
    tractor_outline: [0.4, 0.6, 0.6]   # tractor body: behind P, ahead of P, width (m)
    trailer_outline: [0.35, 0.35, 0.6] # trailer body: behind K, ahead of K, width (m)
