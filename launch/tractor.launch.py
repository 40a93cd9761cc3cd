"""
A real tractor: controller and trajectory publisher (and, optionally, the recorder), no plant.

    ros2 launch tractor_trailer_ros tractor.launch.py [namespace:=agv1]
        [cmd_vel:=/diff_drive_controller/cmd_vel] [cmd_stamped:=true]
        [trailer_odom:=...] [tractor_odom:=/diff_drive_controller/odom] [joint_states:=...]
        [controller:=flat] [params_file:=...] [record:=false]

The remaps connect the package's topics to the robot's. With ros2_control's
diff_drive_controller (Jazzy takes TwistStamped) set ``cmd_stamped:=true``. Until odometry
arrives the controller publishes zero Twists and reports "waiting for ..." on diagnostics.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'tractor_trailer_ros'
REMAPS = (('cmd_vel', 'cmd_vel'), ('trailer_odom', 'trailer/odom'),
          ('tractor_odom', 'tractor/odom'), ('joint_states', 'joint_states'))


def _nodes(context, *args, **kwargs):
    share = get_package_share_directory(PACKAGE)
    get = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    files = [get('params_file') or os.path.join(share, 'config', 'tractor_trailer.yaml')]
    remaps = [(topic, get(arg)) for arg, topic in REMAPS if get(arg) != topic]
    ns = get('namespace')
    stamped = get('cmd_stamped').lower() in ('true', '1')
    nodes = [
        Node(package=PACKAGE, executable='flatness_controller', namespace=ns, output='screen',
             remappings=remaps,
             parameters=files + [{'controller': get('controller'), 'cmd_stamped': stamped}]),
        Node(package=PACKAGE, executable='trajectory_publisher', namespace=ns, output='screen',
             remappings=remaps, parameters=files),
    ]
    if get('record').lower() in ('true', '1'):
        nodes.append(Node(package=PACKAGE, executable='recorder', namespace=ns,
                          output='screen', remappings=remaps, parameters=files))
    return nodes


def generate_launch_description() -> LaunchDescription:
    """Declare the arguments and the nodes."""
    args = [DeclareLaunchArgument(arg, default_value=topic, description=f'topic for {topic}')
            for arg, topic in REMAPS]
    return LaunchDescription(args + [
        DeclareLaunchArgument('namespace', default_value=''),
        DeclareLaunchArgument('controller', default_value='flat'),
        DeclareLaunchArgument('cmd_stamped', default_value='false',
                              description='publish geometry_msgs/TwistStamped on cmd_vel'),
        DeclareLaunchArgument('params_file', default_value=''),
        DeclareLaunchArgument('record', default_value='false'),
        OpaqueFunction(function=_nodes),
    ])
