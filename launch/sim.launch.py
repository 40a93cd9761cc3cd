"""
The simulated system: plant simulator, controller, trajectory publisher, optionally a recorder.

    ros2 launch tractor_trailer_ros sim.launch.py [namespace:=agv1] [controller:=flat]
        [plant:=ideal|realistic|stress] [use_sim_time:=false] [record:=false]
        [params_file:=<a params file, default config/tractor_trailer.yaml>]

``plant`` overlays ``config/<plant>.yaml`` (drive limits, lag, noise, delay, hitch mismatch and
the controller tuning that goes with them) on ``params_file``. Every topic is relative, so with
``namespace:=agv1`` the system lives under ``/agv1``; ``/tf`` stays global (REP-105).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'tractor_trailer_ros'


def _nodes(context, *args, **kwargs):
    share = get_package_share_directory(PACKAGE)
    get = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    files = [get('params_file') or os.path.join(share, 'config', 'tractor_trailer.yaml')]
    plant = get('plant')
    if plant not in ('ideal', 'realistic', 'stress'):
        raise RuntimeError(f"plant must be ideal, realistic or stress, got '{plant}'")
    if plant != 'ideal':
        files.append(os.path.join(share, 'config', f'{plant}.yaml'))
    sim_time = get('use_sim_time').lower() in ('true', '1')
    common = {'use_sim_time': sim_time}
    ns = get('namespace')
    nodes = [
        Node(package=PACKAGE, executable='plant_simulator', namespace=ns, output='screen',
             parameters=files + [{'publish_clock': sim_time}]),
        Node(package=PACKAGE, executable='flatness_controller', namespace=ns, output='screen',
             parameters=files + [common, {'controller': get('controller')}]),
        Node(package=PACKAGE, executable='trajectory_publisher', namespace=ns, output='screen',
             parameters=files + [common]),
    ]
    if get('record').lower() in ('true', '1'):
        nodes.append(Node(package=PACKAGE, executable='recorder', namespace=ns,
                          output='screen', parameters=files + [common]))
    return nodes


def generate_launch_description() -> LaunchDescription:
    """Declare the arguments and the nodes."""
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='', description='e.g. agv1'),
        DeclareLaunchArgument('controller', default_value='flat',
                              description='tracking law: paper | flat | optimal | mpc'),
        DeclareLaunchArgument('plant', default_value='ideal',
                              description='plant preset: ideal | realistic | stress'),
        DeclareLaunchArgument('params_file', default_value='',
                              description='params file (default: config/tractor_trailer.yaml)'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='true: the plant publishes /clock, all use it'),
        DeclareLaunchArgument('record', default_value='false',
                              description='also record a bag under ./bags'),
        OpaqueFunction(function=_nodes),
    ])
