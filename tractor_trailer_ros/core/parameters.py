"""
The one parameter schema of the package: every ROS parameter of every node, declared once.

Each entry gives the name, the type (from its default), the default, the unit, a description,
a closed range or the allowed choices, the nodes that declare it and whether it may change at run
time. Everything else derives from it: the nodes' ``ParameterDescriptor``s and fixed-at-start
lists (``nodes/params.py``), the ``ControllerConfig`` defaults and validation, the CLIs'
defaults, and the check of ``config/tractor_trailer.yaml`` (``test/test_parameters.py``).
Pure data: no ROS import.
"""

import array
import dataclasses
from dataclasses import dataclass
import math
from typing import Any, Dict, Optional, Tuple

CONTROLLER = 'flatness_controller'
PLANT = 'plant_simulator'
TRAJECTORY = 'trajectory_publisher'
RECORDER = 'recorder'
#: The Nav2 controller_server drop-in (``nodes/controller_server.py``): the controller's
#: parameters, those of ``trajectory_publisher`` that plan a path, and Nav2's own.
SERVER = 'controller_server'
NODES = (CONTROLLER, PLANT, TRAJECTORY, RECORDER, SERVER)

#: The tracking laws (``core.controllers`` registers one class per name).
LAWS = ('paper', 'flat', 'optimal', 'mpc')


@dataclass(frozen=True)
class Param:
    """One parameter of one or more nodes (SI units; ``unit`` '' for none)."""

    name: str
    default: Any
    unit: str
    description: str
    nodes: Tuple[str, ...]
    bounds: Optional[Tuple[float, float]] = None
    choices: Optional[Tuple[str, ...]] = None
    runtime: bool = False
    length: Optional[int] = None

    def runtime_in(self, node: str) -> bool:
        """Tell whether ``node`` lets it change at run time (the controller and the server)."""
        return self.runtime and node in (CONTROLLER, SERVER)

    @property
    def kind(self) -> type:
        """Python type of the value: bool, int, float, str or list."""
        return type(self.default)

    @property
    def text(self) -> str:
        """Return the description with unit and choices, as a descriptor shows it."""
        parts = [self.description]
        if self.unit:
            parts.append(f'[{self.unit}]')
        if self.choices:
            parts.append('one of: ' + ', '.join(self.choices))
        return ' '.join(parts)

    def check(self, value: Any) -> Any:
        """Return ``value`` normalised (ints to float, lists to tuples); ValueError naming it."""
        name = self.name
        kind = self.kind
        if kind is bool:
            if not isinstance(value, bool):
                raise ValueError(f'{name} must be true or false, got {value!r}')
            return value
        if kind is str:
            if not isinstance(value, str):
                raise ValueError(f'{name} must be a string, got {value!r}')
            if self.choices is not None and value not in self.choices:
                raise ValueError(f'{name} must be one of {self.choices}, got {value!r}')
            return value
        if kind in (int, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f'{name} must be a number, got {value!r}')
            if kind is int and not float(value).is_integer():
                raise ValueError(f'{name} must be an integer, got {value!r}')
            value = int(value) if kind is int else float(value)
            self._check_range(value)
            return value
        # lists: of numbers, or of strings (a change through the parameter service, as
        # ``ros2 param set`` makes it, arrives as an array.array of doubles)
        if not isinstance(value, (list, tuple, array.array)):
            raise ValueError(f'{name} must be a list, got {value!r}')
        if self.length is not None and len(value) != self.length:
            raise ValueError(f'{name} must have {self.length} entries, got {len(value)}')
        if self.default and isinstance(self.default[0], str):
            if not all(isinstance(v, str) for v in value):
                raise ValueError(f'{name} must be a list of strings, got {value!r}')
            return tuple(value)
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise ValueError(f'{name} must be a list of numbers, got {value!r}')
        out = tuple(float(v) for v in value)
        for v in out:
            self._check_range(v)
        return out

    def _check_range(self, value: float) -> None:
        if not math.isfinite(value):
            raise ValueError(f'{self.name} must be finite, got {value!r}')
        if self.bounds is not None:
            lo, hi = self.bounds
            if not lo <= value <= hi:
                raise ValueError(f'{self.name} must be in [{lo}, {hi}]'
                                 + (f' {self.unit}' if self.unit else '') + f', got {value!r}')


_C, _P, _T, _R, _S = (CONTROLLER,), (PLANT,), (TRAJECTORY,), (RECORDER,), (SERVER,)
_CPT = (CONTROLLER, PLANT, TRAJECTORY)
_CT = (CONTROLLER, TRAJECTORY)
_RECORDED = ['trailer/odom', 'tractor/odom', 'joint_states', 'cmd_vel', 'reference/trajectory',
             'reference/active', 'reference/odom', 'reference/path', 'diagnostics']

SCHEMA: Tuple[Param, ...] = (
    # -- the vehicle and the tracking law (ControllerConfig) ---------------------------------
    Param('hitch_length', 0.5, 'm', 'd = |PK|, tractor axle centre P to trailer axle midpoint K',
          _CPT, (1e-3, 100.0), runtime=True),
    Param('hitch_lengths', [], 'm', 'a tugger train: d_1 ... d_N (1 to 5 trailers), each trailer '
          "axle to its hitch point, the tractor's first; the last trailer is the tracked one. "
          '[] = one trailer of hitch_length (one entry, on-axle: the same)',
          (CONTROLLER, PLANT), (1e-3, 100.0)),
    Param('hitch_offsets', [], 'm', 'with hitch_lengths: a_1 ... a_N, each hitch point this far '
          'behind the previous axle (0 = on the axle; each shorter than the previous trailer); '
          '[] = all on-axle', (CONTROLLER, PLANT), (0.0, 100.0)),
    Param('controller', 'flat', '', "tracking law: 'paper' (eqs 3-8, corrected), 'flat' (exact "
          "flat tracker), 'optimal' (OCP plan from the measured state, then TV-LQR) or 'mpc' "
          '(receding-horizon optimal control, re-solved every mpc_period)', _C,
          choices=LAWS),
    Param('control_rate', 100.0, 'Hz', 'controller rate', _C, (0.1, 2000.0)),
    Param('omega_max', 1.0, 'rad/s', 'limit on |omega| of the tractor', _CT, (1e-3, 100.0),
          runtime=True),
    Param('v_max', 3.0, 'm/s', 'limit on |v| of the tractor', _CT, (1e-3, 100.0), runtime=True),
    Param('paper_poles', [-40.0, -40.0], '1/s', "two error poles of the paper's law, eq. (4), "
          'each < 0', _C, (-1e4, -1e-6), runtime=True, length=2),
    Param('flat_poles', [-6.0, -6.0, -6.0], '1/s', 'three error poles of the flat tracker, '
          'each < 0', _C, (-1e4, -1e-6), runtime=True, length=3),
    Param('train_pole', -1.5, '1/s', "a train's flat law (hitch_lengths): its N + 2 error "
          'poles, all at this value (< 0; slower for a drive with more lag and delay)', _C,
          (-100.0, -1e-3), runtime=True),
    Param('hitch_limit', math.radians(85.0), 'rad', 'the laws never command |phi - theta| '
          'beyond this', _CT, (0.01, 1.5607), runtime=True),
    Param('v_eps', 0.05, 'm/s', 'speed below which the 1/v of the omega channel is '
          'regularised', _C, (1e-4, 10.0), runtime=True),
    Param('low_speed_fade', False, '', 'below v_eps, fade the steering feedback out with the '
          'speed instead of keeping its gain: at rest the tractor does not turn on the spot',
          _C, runtime=True),
    # -- the drive as the controller knows it (0 = no limit / no lag) -------------------------
    Param('accel_limit', 0.0, 'm/s^2', "the drive's limit on |dv/dt| (diff_drive_controller's "
          'linear.x.max_acceleration); 0 = none', _CPT, (0.0, 100.0),
          runtime=True),
    Param('angular_accel_limit', 0.0, 'rad/s^2', "the drive's limit on |domega/dt| "
          '(angular.z.max_acceleration); 0 = none', _CPT, (0.0, 1000.0),
          runtime=True),
    Param('drive_lag', 0.0, 's', "time constant of the drive's first-order lag; 0 = none",
          (CONTROLLER, PLANT), (0.0, 10.0), runtime=True),
    # -- controller 'mpc' (core.mpc_problem) --------------------------------------------------
    Param('mpc_horizon', 3.0, 's', "controller 'mpc': the span it optimises ahead", _C,
          (0.2, 30.0)),
    Param('mpc_period', 0.05, 's', "controller 'mpc': re-solved this often from the measured "
          'state (the command runs at control_rate on the latest solution meanwhile)', _C,
          (0.001, 10.0), runtime=True),
    Param('mpc_step', 0.05, 's', "controller 'mpc': the interval of its decisions (rounded to "
          'whole control periods)', _C, (0.001, 1.0)),
    Param('mpc_solver', 'fatrop', '', "controller 'mpc': the NLP solver (bench/mpc.py measures "
          "them): 'fatrop', 'ipopt', 'sqp-qrqp' or 'rti-qrqp' (one SQP iteration)", _C,
          choices=('fatrop', 'ipopt', 'sqp-qrqp', 'rti-qrqp')),
    Param('mpc_jit', False, '', "controller 'mpc': compile the problem to C with gcc (about 3 "
          'times faster solves); built once per vehicle, drive and horizon (about a minute, at '
          'start) and cached in $XDG_CACHE_HOME/tractor_trailer_ros (default ~/.cache)', _C),
    # -- the controller node -----------------------------------------------------------------
    Param('filter_time_constant', 0.0, 's', 'time constant of the odometry filter (a '
          'model-based observer; 0 = use each measurement as it is)', _C, (0.0, 10.0),
          runtime=True),
    Param('fit_plan', False, '', 'slow a plan that asks more than v_max, omega_max or the '
          "drive's limits allow, uniformly, until it fits", _C),
    Param('late_start_tolerance', 0.5, 's', 'a plan that reaches the controller more than '
          'this after its start, with the tractor at rest, starts when it arrives instead (its '
          "times shift; 'reference/active' shows the plan tracked); 0 = never shift", _C,
          (0.0, 1e6)),
    Param('goal_tolerance', 0.05, 'm', 'after the plan, keep driving along its end until the '
          'trailer is this close to the goal (0 = stop where the plan ends)', _C, (0.0, 10.0),
          runtime=True),
    Param('finish_timeout', 30.0, 's', 'stop with an ERROR if the goal is not reached this long '
          'after the end of the plan', _C, (0.0, 1e6), runtime=True),
    Param('input_timeout', 0.2, 's', 'an input older than this on the steady clock gives a zero '
          'Twist', _C, (1e-3, 60.0), runtime=True),
    Param('jackknife_limit', math.radians(88.0), 'rad', '|phi - theta| beyond this is a '
          'jackknife: zero Twist, ERROR (must exceed hitch_limit)', _C, (0.01, math.pi),
          runtime=True),
    Param('heading_source', 'tractor_odom', '', "tractor heading phi from 'tractor_odom', or "
          "from the hitch angle in 'joint_states'", _C, choices=('tractor_odom', 'joint_states')),
    Param('trailer_pose_source', 'trailer_odom', '', "trailer pose from 'trailer_odom', or "
          "computed from 'tractor_and_hitch' (tractor/odom and joint_states)", _C,
          choices=('trailer_odom', 'tractor_and_hitch')),
    Param('predict_latency', True, '', 'predict the state from its stamp to now with model (1) '
          'and the last command', _C, runtime=True),
    Param('diagnostics_rate', 2.0, 'Hz', 'rate of diagnostics', _C, (0.01, 100.0)),
    Param('max_plan_knots', 200000, '', 'a reference/trajectory with more points is refused at '
          'once (it is decoded off the control thread; 10^5 knots take about 0.3 s)', _C,
          (2, 10 ** 7)),
    Param('plan_in_background', True, '', "decode plans and (controllers 'optimal' and 'mpc') "
          "solve in a thread ('optimal': zero Twist meanwhile; false: in the executor, for "
          'lock-step sim time)',
          _C),
    Param('plan_receiver', 'process', '', "who takes reference/trajectory: a child 'process' "
          "(rclpy takes a message holding the interpreter's lock: 63 ms for 10^5 knots, in "
          'which no control step would run; the child hands the bytes over a pipe) or the '
          "'node' itself (so with plan_in_background false); controller_server plans its own "
          'paths: unused)',
          _C, choices=('node', 'process')),
    Param('base_frame_id', 'base_link', '', "the tractor's frame: of TwistStamped commands, and "
          "its pose with pose_source 'tf'", _C),
    Param('trailer_frame_id', 'trailer_link', '', "the trailer's frame (K), for pose_source 'tf'",
          _C),
    Param('visualization_rate', 5.0, 'Hz', 'rate of the visualization_msgs/MarkerArray on '
          "'visualization' (tractor, trailer, hitch, plan, trail of K) for RViz and Foxglove; 0 = "
          'off', _C, (0.0, 100.0)),
    Param('trigger', 'timer', '', "when a command is computed: on the 'timer' at control_rate, or "
          "as soon as a complete, fresh set of 'odometry' arrives (latency = compute + "
          'transport; the timer then only covers a period without odometry)', _C,
          choices=('timer', 'odometry')),
    Param('pose_source', 'odometry', '', 'poses from the odometry topics, or from /tf (odom -> '
          'base_frame_id, odom -> trailer_frame_id) for a robot that publishes only TF', _C,
          choices=('odometry', 'tf')),
    Param('use_realtime_priority', False, '', "Nav2's: run the node's threads at soft real-time "
          'priority (SCHED_FIFO 90; needs CAP_SYS_NICE or root, else one WARN): cmd_vel keeps '
          'its period on a loaded machine', _C),
    # -- shared by several nodes -------------------------------------------------------------
    Param('frame_id', 'odom', '', 'fixed frame of odometry and plan (REP-105); the controller '
          'rejects a plan in another frame', _CPT),
    Param('cmd_stamped', False, '', "cmd_vel is geometry_msgs/TwistStamped (as ros2_control's "
          'diff_drive_controller takes in Jazzy) instead of Twist', (CONTROLLER, PLANT)),
    Param('hitch_joint', 'hitch_joint', '', 'joint name of the hitch angle phi - theta in '
          "joint_states (a train's: <it>_1 ... <it>_N, every one in each message)",
          (CONTROLLER, PLANT)),
    # -- the plant simulator -----------------------------------------------------------------
    Param('cmd_timeout', 0.5, 's', 'cmd_vel older than this stops the simulated tractor', _P,
          (1e-3, 60.0)),
    Param('initial_state', [0.0, 0.0, 0.0, 0.0], 'm, m, rad, rad', 'initial [x, y, phi, theta] '
          'of K and the two headings', _P, (-1e6, 1e6), length=4),
    Param('integration_step', 0.001, 's', 'RK4 step', _P, (1e-6, 1.0)),
    Param('publish_rate', 100.0, 'Hz', 'odometry rate, and the sim-time step in lock-step', _P,
          (0.1, 10000.0)),
    Param('publish_clock', False, '', 'publish /clock and own simulated time', _P),
    Param('real_time_factor', 1.0, '', 'with publish_clock: sim seconds per wall second; 0 = '
          'lock-step with cmd_vel, as fast as possible', _P, (0.0, 10000.0)),
    Param('lockstep_timeout', 0.05, 's', 'lock-step: advance anyway after this wall time', _P,
          (1e-4, 10.0)),
    Param('trailer_frame_id', 'trailer_link', '', 'child frame of trailer/odom and of its TF (a '
          "train's last cart; the others <it>_1 ... <it>_(N-1))", _P),
    Param('publish_tf', True, '', 'broadcast odom -> base_link and odom -> trailer_link on /tf '
          '(REP-105), stamped like the odometry (skipped, with one log line, without tf2_msgs)',
          _P),
    Param('odom_noise_xy', 0.0, 'm', 'standard deviation of the noise on published x, y', _P,
          (0.0, 10.0)),
    Param('odom_noise_yaw', 0.0, 'rad', 'standard deviation of the noise on published phi, '
          'theta', _P, (0.0, 1.0)),
    Param('hitch_noise', 0.0, 'rad', 'standard deviation of the noise on the hitch angle in '
          'joint_states', _P, (0.0, 1.0)),
    Param('odom_delay', 0.0, 's', 'odometry is published this late, stamped when measured', _P,
          (0.0, 10.0)),
    Param('true_hitch_length', 0.0, 'm', "the simulated trailer's real d (0 = hitch_length)", _P,
          (0.0, 100.0)),
    Param('odom_rate', 0.0, 'Hz', 'odometry (and the hitch angle) measured at this rate, below '
          'the control rate as real encoders and diff_drive_controller (50 Hz) report; 0 = every '
          'plant step of the publishing rate', _P, (0.0, 10000.0)),
    Param('heading_bias', 0.0, 'rad', 'a constant error on the reported trailer heading (a '
          'compass or localisation offset)', _P, (-0.5, 0.5)),
    Param('speed_scale', 1.0, '', 'the true speed over the one the drive reports (a wheel radius '
          '1 % off: 1.01)', _P, (0.5, 2.0)),
    Param('noise_seed', 0, '', 'seed of the noise (reproducible runs)', _P, (0, 2 ** 31 - 1)),
    Param('tractor_frame_id', 'base_link', '', 'child frame of tractor/odom', _P),
    # -- the trajectory publisher ------------------------------------------------------------
    Param('start', [0.0, 0.0], 'm', 'trailer start [x, y] in frame_id', _T, (-1e6, 1e6),
          length=2),
    Param('goal', [5.0, 15.0], 'm', "trailer goal [x, y] in frame_id (the paper's 0 -> 5 m, "
          'y = 3 x)', _T, (-1e6, 1e6), length=2),
    Param('duration', 10.0, 's', "duration t_f of the S-curve (the paper's coefficients imply "
          '10 s, erratum 1)', _T, (1e-3, 1e6)),
    Param('reverse', False, '', 'back the trailer along the segment', _T),
    Param('start_delay', 0.0, 's', 'delay between the start trigger and the trajectory start',
          _T, (0.0, 1e6)),
    Param('start_on_odom', True, '', 'start on the first message on start_topic (else at node '
          'start)', _T),
    Param('controller_node', CONTROLLER, '', 'start a plan only once the node of this name '
          'subscribes to reference/trajectory (the controller does once its law is ready: '
          "the mpc problem built), so a plan never starts before it can be tracked; '' = do "
          'not wait', _T),
    Param('start_topic', 'trailer/odom', '', 'nav_msgs/Odometry topic whose first message '
          'starts the plan', _T),
    Param('sample_rate', 100.0, 'Hz', 'knots per second in reference/trajectory', _T,
          (0.1, 10000.0)),
    Param('reference_rate', 100.0, 'Hz', 'rate of reference/odom', _T, (0.1, 10000.0)),
    Param('route_file', '', '', 'a route (YAML: frame_id, segments of direction and waypoints; '
          "README) instead of the S-curve, or the name of one in config/routes; '' = none", _T),
    Param('path_topic', '', '', "a nav_msgs/Path topic (e.g. 'plan', Nav2's planner): publish "
          "nothing until a path arrives, then plan each one from the trailer's position; '' = "
          'off', _T),
    Param('path_direction', 'forward', '', 'direction of travel along a received path', _T,
          choices=('forward', 'reverse')),
    Param('corner_radius', 1.0, 'm', 'radius of the blends that replace the corners of a route',
          _T, (1e-3, 1e3)),
    Param('path_tolerance', 0.08, 'm', "how far a route's path may deviate from the waypoints "
          "besides its corners (a planner's noise is smoothed within it)", _T, (1e-4, 10.0)),
    Param('child_frame_id', 'trailer_reference', '', 'child frame of reference/odom', _T),
    Param('replan_lead', 0.3, 's', 'a path received while a plan runs is joined onto it this far '
          'ahead of now (planning and transport take place meanwhile)', _T, (0.05, 10.0)),
    Param('max_path_length', 2000.0, 'm', 'longer paths and routes are refused (bounded planning '
          'time and memory)', _T, (1.0, 1e5)),
    Param('max_plan_duration', 1800.0, 's', 'plans longer than this are refused (their knots at '
          "sample_rate must fit the controller's max_plan_knots)", _T, (1.0, 1e5)),
    Param('max_start_offset', 5.0, 'm', 'a path whose nearest point is farther than this from '
          'the trailer is refused (it was planned for another pose)', _T, (0.01, 1e4)),
    # -- the recorder ------------------------------------------------------------------------
    Param('topics', _RECORDED, '', 'topics to record (relative names resolve in the namespace)',
          _R),
    Param('topic_types', [''], '', "optional 'topic:pkg/msg/Type' entries; other types come "
          'from the graph', _R),
    Param('output_dir', 'bags', '', 'directory under which each run gets a new bag directory',
          _R),
    Param('bag_name', '', '', 'bag directory name (empty: <prefix>_<date>_<time>)', _R),
    Param('prefix', 'run', '', 'prefix of generated bag names', _R),
    Param('split_size', 0, 'bytes', 'start a new bag file after this many bytes (0: never)', _R,
          (0, 2 ** 62)),
    Param('split_duration', 0.0, 's', 'start a new bag file after this long (0: never)', _R,
          (0.0, 1e9)),
    Param('flush_period', 1.0, 's', 'flush to disk this often (wall clock)', _R, (0.01, 3600.0)),
    Param('queue_size', 1000, 'messages', 'subscription queue depth per topic', _R,
          (1, 1_000_000)),
    Param('discovery_period', 0.2, 's', 'look for topics not yet typed this often', _R,
          (0.01, 60.0)),
    # -- the Nav2 controller_server drop-in (Nav2's names and defaults) -----------------------
    Param('controller_plugins', ['FollowPath'], '', 'the controller_id values a follow_path goal '
          "may name (each drives with 'controller'); an empty id names the only one", _S),
    Param('goal_checker_plugins', ['goal_checker'], '', 'the goal_checker_id values a goal may '
          "name (each checks goal_tolerance on the trailer); '' names the only one", _S),
    Param('progress_checker_plugins', ['progress_checker'], '', 'the progress_checker_id values '
          "a goal may name; '' names the only one", _S),
    Param('required_movement_radius', 0.5, 'm', 'progress check: the trailer must move this far '
          'within movement_time_allowance, else FAILED_TO_MAKE_PROGRESS', _S, (0.0, 100.0),
          runtime=True),
    Param('movement_time_allowance', 10.0, 's', 'progress check: the time allowed to move '
          'required_movement_radius', _S, (0.01, 1e6), runtime=True),
    Param('failure_tolerance', 0.0, 's', 'how long the control may stay invalid (a jackknife '
          'stop, a fault of the law) before the goal fails with PATIENCE_EXCEEDED; 0 = fail at '
          'once (NO_VALID_CONTROL), -1 = never', _S, (-1.0, 1e6), runtime=True),
    Param('speed_limit_topic', 'speed_limit', '', 'nav2_msgs/SpeedLimit topic (percentage of '
          'v_max, or m/s; 0 = no limit)', _S),
    Param('publish_zero_velocity', True, '', 'publish a zero command when a goal ends '
          '(succeeded, aborted, canceled)', _S, runtime=True),
    Param('enable_stamped_cmd_vel', False, '', "Nav2's name for cmd_stamped: cmd_vel is "
          'geometry_msgs/TwistStamped (either true makes it so)', _S),
    Param('footprint_topics', ['local_costmap/footprint', 'global_costmap/footprint'], '',
          "topics of the costmaps' footprint (geometry_msgs/Polygon in base_frame_id, as "
          "Nav2's Costmap2DROS reads it): the hull of tractor and trailer at the hitch angle",
          _S),
    Param('footprint_rate', 10.0, 'Hz', 'rate of the footprints (and of the PolygonStamped in '
          "frame_id on 'footprint', for RViz); 0 = off", _S, (0.0, 100.0)),
    Param('tractor_outline', [0.4, 0.6, 0.6], 'm', "the tractor's body: [behind, ahead of] its "
          'axle centre P, and its width', _S, (0.0, 100.0), length=3),
    Param('trailer_outline', [0.35, 0.35, 0.6], 'm', "the trailer's body: [behind, ahead of] its "
          'axle midpoint K, and its width', _S, (0.0, 100.0), length=3),
)

#: What the Nav2 controller_server drop-in declares besides its own: every parameter of the
#: controller, and those of ``trajectory_publisher`` that plan a received path.
_SERVER_FROM_TRAJECTORY = ('path_direction', 'corner_radius', 'path_tolerance', 'sample_rate',
                           'replan_lead', 'max_path_length', 'max_plan_duration',
                           'max_start_offset')
SCHEMA = tuple(dataclasses.replace(p, nodes=p.nodes + (SERVER,))
               if CONTROLLER in p.nodes or p.name in _SERVER_FROM_TRAJECTORY else p
               for p in SCHEMA)


def node_params(node: str) -> Dict[str, Param]:
    """Return the parameters that ``node`` declares, by name, in schema order."""
    if node not in NODES:
        raise ValueError(f'unknown node {node!r}; nodes are {NODES}')
    return {p.name: p for p in SCHEMA if node in p.nodes}


def param(name: str, node: str = CONTROLLER) -> Param:
    """Return the schema entry of ``name`` as ``node`` declares it."""
    table = node_params(node)
    if name not in table:
        raise KeyError(f'{node} has no parameter {name!r}')
    return table[name]


def default(name: str, node: str = CONTROLLER) -> Any:
    """Return the default of ``name`` (lists as tuples, so it can be a dataclass default)."""
    value = param(name, node).default
    return tuple(value) if isinstance(value, list) else value


def markdown_table() -> str:
    """Return the schema as the Markdown table of ``doc/parameters.md`` (a test compares)."""
    rows = ['| parameter | nodes | default | unit | range or choices | run time | description |',
            '|---|---|---|---|---|---|---|']
    for p in SCHEMA:
        limits = (', '.join(p.choices) if p.choices else
                  f'[{p.bounds[0]:g}, {p.bounds[1]:g}]' if p.bounds else '')
        default = p.default if not isinstance(p.default, float) else f'{p.default:.6g}'
        text = p.description.replace('|', '/')
        rows.append(f"| `{p.name}` | {', '.join(p.nodes)} | `{default}` | {p.unit} | {limits} "
                    f"| {'yes' if p.runtime else ''} | {text} |")
    return '\n'.join(rows) + '\n'
