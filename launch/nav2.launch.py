"""
Nav2 with a trailer: this package's controller_server in place of Nav2's, and the plant.

    ros2 launch tractor_trailer_ros nav2.launch.py [namespace:=agv1] [controller:=flat|mpc]
        [plant:=ideal|realistic|stress|sensors] [params_file:=nav2_params.yaml]
        [use_sim_time:=true] [autostart:=true] [simulate:=true]

``trailer_controller_server`` runs as the lifecycle node ``controller_server`` (Nav2's name, so
bt_navigator's ``follow_path`` and lifecycle_manager find it); ``autostart`` configures and
activates it here (leave it false when Nav2's lifecycle_manager manages it: add
``controller_server`` to its ``node_names``). ``simulate`` adds the plant simulator (the
trailer's and the tractor's odometry, /tf) for a run without a robot. Parameters, later
winning: ``config/tractor_trailer.yaml``, the preset's overlay, ``params_file`` (bare sections
read inside ``namespace``, as Nav2's launch files do), the arguments. The server reads a file's
``flatness_controller`` section, then its own ``controller_server`` one (doc/nav2.md).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition
from tractor_trailer_ros.core.parameters import PLANT, SERVER
from tractor_trailer_ros.launching import flag, overrides, params_files

PACKAGE = 'tractor_trailer_ros'
GIVEN = ('controller', 'use_sim_time', 'cmd_stamped', 'hitch_lengths', 'hitch_offsets')


def _nodes(context, *args, **kwargs):
    get = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    ns = get('namespace')
    files = params_files(get('plant'), get('params_file'), ns)
    values = overrides(get, list(GIVEN))
    server = LifecycleNode(package=PACKAGE, executable='trailer_controller_server',
                           name='controller_server', namespace=ns, output='screen',
                           parameters=files + ([values[SERVER]] if values[SERVER] else []))
    out = [server]
    if flag('autostart', get('autostart')):
        def change(transition):
            return EmitEvent(event=ChangeState(
                lifecycle_node_matcher=lambda action: action is server,
                transition_id=transition))
        started = []  # (once: a later ros2 lifecycle set configure is the user's to follow)

        def activate_once(context, *args, **kwargs):
            if started:
                return []
            started.append(True)
            return [change(Transition.TRANSITION_ACTIVATE)]
        out += [RegisterEventHandler(OnStateTransition(
                    target_lifecycle_node=server, start_state='configuring',
                    goal_state='inactive', entities=[OpaqueFunction(function=activate_once)])),
                change(Transition.TRANSITION_CONFIGURE)]
    if flag('simulate', get('simulate')):
        out.append(Node(package=PACKAGE, executable='plant_simulator', namespace=ns,
                        output='screen',
                        parameters=files + ([values[PLANT]] if values[PLANT] else [])))
    return out


def generate_launch_description() -> LaunchDescription:
    """Declare the arguments and the nodes."""
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='', description='e.g. agv1'),
        DeclareLaunchArgument('controller', default_value='',
                              description='tracking law: paper | flat | optimal | mpc (empty: '
                              'the files, flat by default)'),
        DeclareLaunchArgument('plant', default_value='ideal',
                              description='plant preset: ideal | realistic | stress | sensors'),
        DeclareLaunchArgument('params_file', default_value='',
                              description='your params file, over the package and the preset'),
        DeclareLaunchArgument('use_sim_time', default_value='',
                              description='true: the plant publishes /clock, all use it'),
        DeclareLaunchArgument('cmd_stamped', default_value='',
                              description='cmd_vel as TwistStamped (server and plant)'),
        DeclareLaunchArgument('autostart', default_value='true',
                              description='configure and activate the server here (false: '
                              "Nav2's lifecycle_manager does)"),
        DeclareLaunchArgument('simulate', default_value='true',
                              description='run the plant simulator (false: a real robot)'),
        DeclareLaunchArgument('hitch_lengths', default_value='',
                              description="a tugger train's d_1,...,d_N (m), e.g. [0.5,0.5]"),
        DeclareLaunchArgument('hitch_offsets', default_value='',
                              description='each hitch a_i behind the previous axle (m)'),
        OpaqueFunction(function=_nodes),
    ])
