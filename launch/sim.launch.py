"""
The simulated system: plant simulator, controller, trajectory publisher, optionally a recorder.

    ros2 launch tractor_trailer_ros sim.launch.py [namespace:=agv1] [controller:=flat|mpc|...]
        [plant:=ideal|realistic|stress|sensors] [params_file:=mine.yaml] [use_sim_time:=true]
        [record:=true] [route_file:=dock] [path_topic:=plan] [start_delay:=1.0]
        [hitch_lengths:=[0.5,0.5]] [hitch_offsets:=[0.0,0.2]]

Parameters, later winning: ``config/tractor_trailer.yaml``, the plant preset's overlay
``config/<plant>.yaml``, ``params_file`` (its bare node sections read inside ``namespace``, as
Nav2's launch files do), then the arguments given here (an empty one keeps the files' value).
A missing or unreadable params file or a bad argument: one line, exit 1. Every topic is
relative, so with ``namespace:=agv1`` the system lives under ``/agv1``; ``/tf`` stays global.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from tractor_trailer_ros.core.parameters import CONTROLLER, PLANT, RECORDER, TRAJECTORY
from tractor_trailer_ros.launching import flag, overrides, params_files

PACKAGE = 'tractor_trailer_ros'
GIVEN = ('controller', 'use_sim_time', 'route_file', 'path_topic', 'start_delay', 'hitch_lengths',
         'hitch_offsets')


def _nodes(context, *args, **kwargs):
    get = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    ns = get('namespace')
    files = params_files(get('plant'), get('params_file'), ns)
    values = overrides(get, list(GIVEN))
    names = [(PLANT, 'plant_simulator'), (CONTROLLER, 'flatness_controller'),
             (TRAJECTORY, 'trajectory_publisher')]
    if flag('record', get('record')):
        names.append((RECORDER, 'recorder'))
    return [Node(package=PACKAGE, executable=exe, namespace=ns, output='screen',
                 parameters=files + ([values[node]] if values[node] else []))
            for node, exe in names]


def generate_launch_description() -> LaunchDescription:
    """Declare the arguments and the nodes."""
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='', description='e.g. agv1'),
        DeclareLaunchArgument('controller', default_value='',
                              description='tracking law: paper | flat | optimal | mpc (empty: '
                              'the files, flat by default)'),
        DeclareLaunchArgument('plant', default_value='ideal',
                              description='plant preset: ideal | realistic | stress'),
        DeclareLaunchArgument('params_file', default_value='',
                              description='your params file, over the package and the preset'),
        DeclareLaunchArgument('use_sim_time', default_value='',
                              description='true: the plant publishes /clock, all use it'),
        DeclareLaunchArgument('record', default_value='false',
                              description='also record a bag under ./bags'),
        DeclareLaunchArgument('route_file', default_value='',
                              description='a route file, or a name in config/routes (dock, ...)'),
        DeclareLaunchArgument('path_topic', default_value='',
                              description="plan each nav_msgs/Path on this topic (Nav2: 'plan')"),
        DeclareLaunchArgument('start_delay', default_value='',
                              description='s between the start trigger and the plan start'),
        DeclareLaunchArgument('hitch_lengths', default_value='',
                              description="a tugger train's d_1,...,d_N (m), e.g. [0.5,0.5]"),
        DeclareLaunchArgument('hitch_offsets', default_value='',
                              description='each hitch a_i behind the previous axle (m)'),
        OpaqueFunction(function=_nodes),
    ])
