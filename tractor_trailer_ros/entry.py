"""
The executables' entry points: a Ctrl-C (or SIGTERM) during the imports ends quietly.

Importing a node takes 1-15 s (rclpy, numpy, scipy, casadi); a signal then used to print a
KeyboardInterrupt traceback. Until the node's own handlers take over (``nodes.common.run_node``,
right after ``rclpy.init``) a signal ends the process at once with exit code 0: nothing has been
commanded yet, so there is no zero Twist to send.
"""

import importlib
import os
import signal
import sys
from typing import Any


def _leave(signum: int, frame: Any) -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # pragma: no cover - a closed stream
            pass
    os._exit(0)


def _run(module: str) -> int:
    """
    Import ``tractor_trailer_ros.<module>`` under the quiet handlers, then run its main().

    A node's ``run_node`` installs its own handlers; an application gets Python's back, and a
    Ctrl-C while it runs is exit code 130 without a traceback.
    """
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _leave)
    main = importlib.import_module(f'tractor_trailer_ros.{module}').main
    if module.startswith('apps.'):
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        try:
            return main()
        except KeyboardInterrupt:
            print(f"{module.split('.')[-1]}: interrupted", file=sys.stderr)
            return 130
    return main()


def trajectory_publisher() -> int:
    """``ros2 run tractor_trailer_ros trajectory_publisher``."""
    return _run('nodes.trajectory_publisher')


def flatness_controller() -> int:
    """``ros2 run tractor_trailer_ros flatness_controller``."""
    return _run('nodes.flatness_controller')


def plant_simulator() -> int:
    """``ros2 run tractor_trailer_ros plant_simulator``."""
    return _run('nodes.plant_simulator')


def recorder() -> int:
    """``ros2 run tractor_trailer_ros recorder``."""
    return _run('nodes.recorder')


def simulate() -> int:
    """``ros2 run tractor_trailer_ros simulate``."""
    return _run('apps.simulate')


def demo() -> int:
    """``ros2 run tractor_trailer_ros demo``."""
    return _run('apps.demo')


def analyze() -> int:
    """``ros2 run tractor_trailer_ros analyze``."""
    return _run('apps.analyze')


def fleet() -> int:
    """``ros2 run tractor_trailer_ros fleet``."""
    return _run('apps.fleet')
