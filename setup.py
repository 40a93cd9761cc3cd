"""ament_python setup for tractor_trailer_ros."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'tractor_trailer_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench', 'bench.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/routes', glob('config/routes/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='tractor_trailer_ros maintainers',
    maintainer_email='maintainers@tractor-trailer-ros.invalid',
    description='Flatness-based trailer trajectory tracking for tractor-trailer AGVs',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'simulate = tractor_trailer_ros.entry:simulate',
            'trajectory_publisher = tractor_trailer_ros.entry:trajectory_publisher',
            'flatness_controller = tractor_trailer_ros.entry:flatness_controller',
            'plant_simulator = tractor_trailer_ros.entry:plant_simulator',
            'recorder = tractor_trailer_ros.entry:recorder',
            'trailer_controller_server = tractor_trailer_ros.entry:trailer_controller_server',
            'demo = tractor_trailer_ros.entry:demo',
            'analyze = tractor_trailer_ros.entry:analyze',
            'fleet = tractor_trailer_ros.entry:fleet',
        ],
    },
)
