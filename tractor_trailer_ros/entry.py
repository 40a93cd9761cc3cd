"""
The executables' entry points: a Ctrl-C (or SIGTERM) during the imports ends quietly.

Importing a node takes 1-15 s (rclpy, numpy, scipy, casadi); a signal then used to print a
KeyboardInterrupt traceback. Until the node's own handlers take over (``nodes.common.run_node``,
right after ``rclpy.init``) a signal ends the process at once with exit code 0: nothing has been
commanded yet, so there is no zero Twist to send.
"""

import functools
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


# Each executable of setup.py's console_scripts: the module whose main() it runs.
trajectory_publisher = functools.partial(_run, 'nodes.trajectory_publisher')
flatness_controller = functools.partial(_run, 'nodes.flatness_controller')
plant_simulator = functools.partial(_run, 'nodes.plant_simulator')
recorder = functools.partial(_run, 'nodes.recorder')
trailer_controller_server = functools.partial(_run, 'nodes.controller_server')
simulate = functools.partial(_run, 'apps.simulate')
demo = functools.partial(_run, 'apps.demo')
analyze = functools.partial(_run, 'apps.analyze')
fleet = functools.partial(_run, 'apps.fleet')
