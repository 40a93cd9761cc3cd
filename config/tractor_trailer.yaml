# Parameters of the tractor_trailer_ros nodes (ROS 2 params file; SI units, REP-103).
# Load with:  ros2 run tractor_trailer_ros <node> --ros-args --params-file config/tractor_trailer.yaml
# `simulate --params-file` reads the same file. The paper gives no hitch length, control rate or
# speed limit: the values below are this package's choices (see README, "What the paper leaves open").
/**:
  ros__parameters:
    hitch_length: 0.5          # d = |PK| (m), on-axle hitch
    control_rate: 100.0        # controller rate (Hz)
    omega_max: 1.0             # |omega| limit (rad/s), the paper's
    v_max: 3.0                 # |v| limit (m/s); the paper's S-curve peaks at 2.37 m/s
    controller: flat           # paper | flat
    paper_poles: [-40.0, -40.0]        # error poles of the paper's law, eq. (4) (1/s)
    flat_poles: [-6.0, -6.0, -6.0]     # error poles of the exact flat tracker (1/s)
    hitch_limit: 1.4835        # never command |phi - theta| beyond this (rad, 85 deg)
    v_eps: 0.05                # speed below which 1/v is regularised (m/s)
    input_timeout: 0.2         # controller: inputs older than this give a zero Twist (s)
    cmd_timeout: 0.5           # plant simulator: cmd_vel older than this stops the tractor (s)

trajectory_publisher:
  ros__parameters:
    start: [0.0, 0.0]          # trailer start (m, frame odom)
    goal: [5.0, 15.0]          # trailer goal (m, frame odom): the paper's 0 -> 5 m, y = 3 x
    duration: 10.0             # t_f (s): the paper's coefficients imply 10 s (erratum 1)
    start_delay: 0.0           # wait this long after start, or ...
    start_on_odom: true        # ... start on the first trailer odometry

plant_simulator:
  ros__parameters:
    initial_state: [0.0, 0.0, 0.0, 0.0]   # [x, y, phi, theta] (m, m, rad, rad): the paper's q(0) = 0
    integration_step: 0.001    # RK4 step (s)
    publish_rate: 100.0        # odometry rate (Hz)
