"""
A real tractor: controller and trajectory publisher (and, optionally, the recorder), no plant.

    ros2 launch tractor_trailer_ros tractor.launch.py [namespace:=agv1]
        [cmd_vel:=/diff_drive_controller/cmd_vel] [cmd_stamped:=true]
        [trailer_odom:=...] [tractor_odom:=/diff_drive_controller/odom] [joint_states:=...]
        [controller:=flat] [params_file:=...] [record:=false] [use_sim_time:=...]
        [route_file:=dock] [path_topic:=plan] [start_delay:=1.0]

The remaps connect the package's topics to the robot's. With ros2_control's
diff_drive_controller (Jazzy takes TwistStamped) set ``cmd_stamped:=true``. Until odometry
arrives the controller publishes zero Twists and reports "waiting for ..." on diagnostics.
Parameters are layered as in ``sim.launch.py`` (no plant preset).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from tractor_trailer_ros.core.parameters import CONTROLLER, RECORDER, TRAJECTORY
from tractor_trailer_ros.launching import flag, overrides, params_files

PACKAGE = 'tractor_trailer_ros'
REMAPS = (('cmd_vel', 'cmd_vel'), ('trailer_odom', 'trailer/odom'),
          ('tractor_odom', 'tractor/odom'), ('joint_states', 'joint_states'))
GIVEN = ('controller', 'cmd_stamped', 'use_sim_time', 'route_file', 'path_topic',
         'start_delay', 'hitch_lengths', 'hitch_offsets')


def _nodes(context, *args, **kwargs):
    get = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    ns = get('namespace')
    files = params_files('ideal', get('params_file'), ns)
    values = overrides(get, list(GIVEN))
    remaps = [(topic, get(arg)) for arg, topic in REMAPS if get(arg) != topic]
    names = [(CONTROLLER, 'flatness_controller'), (TRAJECTORY, 'trajectory_publisher')]
    if flag('record', get('record')):
        names.append((RECORDER, 'recorder'))
    return [Node(package=PACKAGE, executable=exe, namespace=ns, output='screen',
                 remappings=remaps, parameters=files + ([values[node]] if values[node] else []))
            for node, exe in names]


def generate_launch_description() -> LaunchDescription:
    """Declare the arguments and the nodes."""
    args = [DeclareLaunchArgument(arg, default_value=topic, description=f'topic for {topic}')
            for arg, topic in REMAPS]
    return LaunchDescription(args + [
        DeclareLaunchArgument('namespace', default_value=''),
        DeclareLaunchArgument('controller', default_value='',
                              description="paper | flat | optimal | mpc ('': the files')"),
        DeclareLaunchArgument('cmd_stamped', default_value='',
                              description='true: publish geometry_msgs/TwistStamped on cmd_vel'),
        DeclareLaunchArgument('params_file', default_value=''),
        DeclareLaunchArgument('record', default_value='false'),
        DeclareLaunchArgument('use_sim_time', default_value=''),
        DeclareLaunchArgument('route_file', default_value=''),
        DeclareLaunchArgument('path_topic', default_value=''),
        DeclareLaunchArgument('start_delay', default_value=''),
        DeclareLaunchArgument('hitch_lengths', default_value='',
                              description="a tugger train's d_1,...,d_N (m), e.g. [0.5,0.5]"),
        DeclareLaunchArgument('hitch_offsets', default_value='',
                              description='each hitch a_i behind the previous axle (m)'),
        OpaqueFunction(function=_nodes),
    ])
