"""Pieces shared by the node modules: QoS profiles and the Jazzy ``main()`` shape."""

import contextlib
import ctypes
import faulthandler
import functools
import gc
import os
import signal
import sys
import threading
from typing import Any, Callable, Iterator, List, Optional, Tuple

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from ..config_file import command_line_params, ConfigError, node_fqn, read_params_file
from ..config_file import sections_missed

#: Latched topics (the plan, the path): late joiners get the last message.
LATCHED_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


#: Executors by name: 'events' is rclpy's EventsExecutor (Jazzy, rclpy.experimental: the wait
#: set lives in C++, about twice the lock-step demo's speed), 'single' the SingleThreadedExecutor.
EXECUTORS = ('events', 'single')
#: The environment variable that picks the executor of ``ros2 run`` nodes (default 'single').
EXECUTOR_ENV = 'TRACTOR_TRAILER_EXECUTOR'


def make_executor(kind: str = 'events', context: Optional[Any] = None) -> Any:
    """Return an executor of ``kind`` on ``context``; 'events' falls back to 'single' if absent."""
    if kind not in EXECUTORS:
        raise ValueError(f'executor must be one of {EXECUTORS}, got {kind!r}')
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # pragma: no cover - an rclpy before Jazzy
            pass
        else:
            # it calls faulthandler.enable(), which needs sys.stderr to be a real file (not so
            # under a captured stderr, e.g. pytest): lend it the process's own stderr meanwhile
            err = sys.stderr
            try:
                err.fileno()
            except (AttributeError, OSError, ValueError):
                sys.stderr = sys.__stderr__
            try:
                return EventsExecutor(context=context)
            except (OSError, ValueError):  # pragma: no cover - no usable stderr at all
                pass
            finally:
                sys.stderr = err
    return SingleThreadedExecutor(context=context)


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """
    Collect once, then keep the heap built so far out of the collector's walks meanwhile.

    A full collection walks every live object: 12 ms in a controller process (46 000 objects
    after its imports), a missed 100 Hz period each time it comes. Frozen objects (modules,
    nodes, a built MPC problem) are not walked again, so what remains is the loop's own garbage.
    """
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def check_params_files(argv: List[str]) -> Optional[str]:
    """Say what is wrong with a ``--params-file`` argument (unreadable, not YAML), or None."""
    for i, arg in enumerate(argv[:-1]):
        if arg == '--params-file':
            try:
                read_params_file(argv[i + 1])
            except ConfigError as exc:
                return str(exc)
    return None


class _Stop:
    """Set by SIGINT/SIGTERM; the spin loop ends at its next turn (no exception mid-callback)."""

    requested = False

    @classmethod
    def handler(cls, signum: int, frame: object) -> None:
        cls.requested = True


@functools.lru_cache(maxsize=1)
def _c_signal() -> Optional[Callable[[int, int], Any]]:
    """Return the C library's ``signal()``, or None where there is none."""
    try:
        c_signal = ctypes.CDLL(None, use_errno=True).signal
    except (AttributeError, OSError):  # pragma: no cover - no C library's signal()
        return None
    c_signal.restype = ctypes.c_void_p
    c_signal.argtypes = [ctypes.c_int, ctypes.c_void_p]
    return c_signal


def _dropped(signum: int, frame: object) -> None:
    """Do nothing: a stop signal caught while the process stops anyway."""


def ignore_stop_signals(stops: Tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)) -> None:
    """
    Ignore ``stops`` (SIGINT and SIGTERM) from now on, without the interpreter's race message.

    ``signal.signal(SIGINT, SIG_IGN)`` alone has a window: a signal caught between its check of
    pending signals and the kernel's change (``ros2 launch`` forwards the SIGINT a terminal's
    group got too, milliseconds apart) is left pending with the handler already "ignore", and
    the next check prints "OSError: Signal 2 ignored due to race condition" with a traceback.
    Here a Python no-op takes such signals first, the kernel is told to ignore them (no signal
    is caught after that), then Python's table says so: a signal caught before runs the no-op.
    """
    for sig in stops:
        signal.signal(sig, _dropped)
    c_signal = _c_signal()
    for sig in stops:
        if c_signal is not None:
            c_signal(int(sig), 1)  # SIG_IGN
    for sig in stops:
        signal.signal(sig, signal.SIG_IGN)


#: The interpreter's thread switch interval in a node's process with worker threads (s): a
#: CPU-bound thread (decoding a plan, planning a path) keeps the GIL for the switch interval
#: (5 ms by default) each time the control step gives it up (a wait, a publish), and a step
#: gives it up a few times; at 0.5 ms a step waits for the worker 10 times less.
SWITCH_INTERVAL = 0.0005

#: Wall seconds a process's ROS teardown may take before it exits anyway (teardown_watchdog).
TEARDOWN_TIMEOUT = 10.0


@contextlib.contextmanager
def teardown_watchdog(timeout: float = TEARDOWN_TIMEOUT) -> Iterator[None]:
    """
    End the process (exit 1, every thread's traceback on stderr) if the block outlasts timeout.

    Destroying a node can deadlock inside Fast DDS 2.14: the participant's destruction
    (``DomainParticipant::set_listener``) spins at 100 % CPU waiting for a discovery callback
    that waits for it in turn, seen when another process's participant left at the same
    instant. A Python thread dumps the tracebacks holding the GIL (faulthandler's own
    watchdog walks the threads' frames without it, and a thread still running Python under
    it crashed the process, SIGSEGV); faulthandler's C watchdog, ``TEARDOWN_GRACE`` s later,
    ends a teardown that holds the GIL itself.
    """
    err = _stderr_with_fd()
    if err is None:  # pragma: no cover - no stderr with a file descriptor at all: no watchdog
        yield
        return
    done = threading.Event()

    def expire() -> None:
        if done.wait(timeout):
            return
        err.write(f'Timeout ({timeout:.1f} s): the teardown did not end\n')
        err.flush()
        faulthandler.dump_traceback(file=err, all_threads=True)
        os._exit(1)

    threading.Thread(target=expire, name='teardown-watchdog', daemon=True).start()
    faulthandler.dump_traceback_later(timeout + TEARDOWN_GRACE, exit=True, file=err)
    try:
        yield
    finally:
        done.set()
        faulthandler.cancel_dump_traceback_later()


#: Seconds after TEARDOWN_TIMEOUT at which a teardown holding the GIL is ended too.
TEARDOWN_GRACE = 5.0


def _stderr_with_fd() -> Optional[Any]:
    """Return sys.stderr, else sys.__stderr__, whichever has a file descriptor (or None)."""
    for err in (sys.stderr, sys.__stderr__):  # (a captured stderr, e.g. pytest's, has no fd)
        try:
            err.fileno()
        except (AttributeError, OSError, ValueError):
            continue
        return err
    return None


def command_line_overrides(argv: List[str], node_name: str) -> Tuple[List[Any], List[str]]:
    """
    Return the Parameters the command line gives ``node_name``, and warnings about its files.

    Later wins (``config_file.command_line_params``): a second ``--params-file``, a launch
    argument (launch_ros passes it as the last file) and ``-p`` override a node section of an
    earlier file, which rcl alone would not do. A warning names a section that names the
    node but misses it in its namespace (``flatness_controller:`` under ``/agv1``).
    """
    from .params import overrides  # (rcl_interfaces: imported with the node anyway)
    namespace, name, values = command_line_params(argv, node_name)
    warnings = []
    for i, arg in enumerate(argv[:-1]):
        if arg == '--params-file':
            for key in sections_missed(argv[i + 1], name, namespace):
                warnings.append(
                    f"params file {argv[i + 1]}: section '{key}' does not apply to "
                    f"{node_fqn(name, namespace)} (a name without '/' is the root namespace); "
                    f"'/**/{name}' applies in every namespace")
    nested = sorted(k for k in values if '.' in k)  # (Nav2's plugin parameters, e.g.)
    if nested:
        taken = [f'{k} as {NAV2_NESTED[k]}' for k in nested if k in NAV2_NESTED]
        for k in nested:
            if k in NAV2_NESTED and NAV2_NESTED[k] not in values:
                values[NAV2_NESTED[k]] = values[k]
        left = [k for k in nested if k not in NAV2_NESTED]
        warnings.append(f'{node_fqn(name, namespace)}: ' + '; '.join(
            ([f"taken: {', '.join(taken)}"] if taken else [])
            + ([f"not parameters here, ignored: {', '.join(left)}"] if left else [])))
    return overrides(values, node_name), warnings


#: Nav2's nested names of what the controller_server drop-in calls otherwise (same meaning).
NAV2_NESTED = {'progress_checker.required_movement_radius': 'required_movement_radius',
               'progress_checker.movement_time_allowance': 'movement_time_allowance'}


def realtime_priority(priority: int = 90) -> str:
    """
    Give every thread of this process SCHED_FIFO ``priority``, as Nav2's use_realtime_priority.

    Threads started later inherit it: all at one priority, so that no thread holding the GIL
    is preempted by another process (a worker at normal priority, tried, held the control step
    up to 0.37 s on a loaded machine). Returns '' or why it could not.
    """
    try:
        for tid in os.listdir('/proc/self/task'):
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        return f'SCHED_FIFO {priority} refused ({exc}): normal priority'
    return ''


def run_node(factory: Callable[..., Node], args: Optional[List[str]] = None,
             on_shutdown: Optional[Callable[[Node], None]] = None,
             node_name: Optional[str] = None,
             executor_factory: Optional[Callable[[], Any]] = None) -> int:
    """
    Init rclpy, spin the node until SIGINT/SIGTERM, clean up; return an exit code.

    SIGINT and SIGTERM are handled here rather than by rclpy, so ``on_shutdown`` (zero Twist,
    closing a bag) still runs with a valid context; they only set a flag that ends the spin loop
    at its next turn, so no exception is raised inside a callback or ``take_message`` (which
    turned a signal under an odometry flood into a RuntimeError traceback). A parameter
    rejected at start (out of its declared range, bad value) is one error line and exit code 1,
    not a traceback. With ``node_name`` (the schema's name of the node) the command line's
    parameters apply with a later one winning (``command_line_overrides``). ``executor_factory``
    makes the executor instead of ``TRACTOR_TRAILER_EXECUTOR``'s.
    """
    argv = list(sys.argv if args is None else args)
    problem = check_params_files(argv)
    if problem:
        print(f'[ERROR] {problem}', file=sys.stderr)
        return 1
    try:
        params, warnings = (command_line_overrides(argv, node_name) if node_name
                            else ([], []))
    except ConfigError as exc:
        print(f'[ERROR] {exc}', file=sys.stderr)
        return 1
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: B902 - rclpy raises its RCLError for bad --ros-args
        print(f'[ERROR] cannot start: {exc}'.splitlines()[0], file=sys.stderr)
        return 1
    _Stop.requested = False
    previous = {sig: signal.signal(sig, _Stop.handler)
                for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    code = 0
    try:
        node = factory(parameter_overrides=params) if node_name else factory()
        for line in warnings:
            node.get_logger().warning(line)
        executor = (executor_factory() if executor_factory is not None
                    else make_executor(os.environ.get(EXECUTOR_ENV, 'single')))
        executor.add_node(node)
        with frozen_heap():
            while rclpy.ok() and not _Stop.requested:
                executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, TypeError, rclpy.exceptions.InvalidParameterValueException,
            rclpy.exceptions.ParameterException) as exc:
        print(f'[ERROR] {exc}', file=sys.stderr)
        code = 1
    finally:
        ignore_stop_signals()
        if node is not None and on_shutdown is not None:
            on_shutdown(node)  # (the zero command, the bag closed: before anything can hang)
        with teardown_watchdog():
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
        if not _Stop.requested:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        # else a signal ends the process: further ones (``ros2 launch`` forwards SIGINT to a
        # process that got it from the terminal's group too) stay ignored, so the interpreter's
        # shutdown prints no KeyboardInterrupt traceback
    return code
