"""Shared pytest configuration and in-process ROS helpers (one Context per test, no sleeps)."""

import os
import time
from typing import Callable

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

# Every Context and subprocess of this test session talks on its own DDS domain, on loopback
# only: concurrent test runs (or a live robot) on the same machine cannot leak messages in.
TEST_DOMAIN_ID = str(1 + os.getpid() % 100)
os.environ['ROS_DOMAIN_ID'] = TEST_DOMAIN_ID
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


@pytest.fixture
def ctx():
    """Give a fresh, initialised Context, shut down after the test."""
    context = Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture
def executor(ctx):
    """Give a SingleThreadedExecutor on the test's Context; its nodes are destroyed afterwards."""
    ex = SingleThreadedExecutor(context=ctx)
    yield ex
    for node in list(ex.get_nodes()):
        ex.remove_node(node)
        node.destroy_node()
    ex.shutdown()


def spin_until(executor: SingleThreadedExecutor, condition: Callable[[], bool],
               timeout: float = 10.0) -> bool:
    """Spin until ``condition()`` is true; False if ``timeout`` wall seconds pass first."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.01)
    return True


@pytest.fixture
def spin(executor):
    """Give spin_until bound to the test's executor (condition, timeout in s)."""
    return lambda condition, timeout=10.0: spin_until(executor, condition, timeout)


def pytest_addoption(parser):
    parser.addoption('--run-slow', action='store_true',
                     help='also run the tests marked slow (optimal-control bounds, repeats)')


def pytest_configure(config):
    for marker in ('flake8', 'linter', 'pep257'):
        config.addinivalue_line('markers', f'{marker}: lint check')
    config.addinivalue_line('markers', 'slow: a long test, run with --run-slow (or -m slow)')


def pytest_collection_modifyitems(config, items):
    """Skip the slow tests unless ``--run-slow`` or a ``-m`` expression names them."""
    if config.getoption('--run-slow') or 'slow' in (config.getoption('-m') or ''):
        return
    skip = pytest.mark.skip(reason='slow: run with --run-slow')
    for item in items:
        if item.get_closest_marker('slow') is not None:
            item.add_marker(skip)
