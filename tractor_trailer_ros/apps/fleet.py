"""
``fleet``: N tractor-trailers on one machine, on the wall clock, in namespaces ``/agv<i>``.

Each vehicle is a trajectory publisher, a flatness controller and a plant simulator in its own
namespace (``/agv3/cmd_vel``, ``/agv3/trailer/odom``, ...), with its own plan: the paper's
S-curve shifted ``--spacing`` m east per vehicle, or a ``route_file`` set for it. Its parameters
are layered by ``vehicle_params``: a plant preset per vehicle (``--plant realistic,stress``,
cycled), ``config/fleet.yaml`` (controllers on ``trigger: odometry``), then ``--params-file``,
whose ``/agv<i>/**`` sections set one vehicle. The vehicles are shared out over ``--processes``
worker processes (default: one per CPU, at most N), each spinning its nodes on one executor;
``--record DIR`` records every vehicle into one bag. When every vehicle has reached its goal, or
given up, or ``--timeout`` wall seconds have passed, it prints one line per vehicle (goal error,
position RMS against its plan, control periods missed) and exits 0 when all reached their
goals; ``--json`` prints one object with an entry per vehicle (``namespace``, ``goal_error`` m,
``position_rms`` m, ``missed_periods``, ``missed_at`` [steady s, gap s], ``status``, ``plant``,
``trigger``) and the workers' CPU time.

Usage: ``ros2 run tractor_trailer_ros fleet --vehicles 5 [--plant realistic] [--json]``
"""

import argparse
import json
import math
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable, Dict, List, Optional

from ..config_file import (add_plant_arguments, config_file, ConfigError, default_params_file,
                           node_values, preset_files)
from ..core.parameters import NODES
from ..nodes import common


def vehicle_params(i: int, presets: Optional[List[str]] = None,
                   params_files: Optional[List[str]] = None,
                   seed: Optional[int] = None) -> Dict[str, Any]:
    """
    Return the parameter values of vehicle ``i`` (1-based, namespace ``/agv<i>``).

    Layers, later winning: the default params file, the vehicle's plant preset (``presets``
    cycled over the vehicles), ``config/fleet.yaml``, then ``params_files``; in each file the
    sections that match ``/agv<i>/<node>`` as in ROS (``/**``, ``/agv<i>/**``,
    ``/**/<node>``, ``/agv<i>/<node>``), a bare ``<node>`` read inside ``/agv<i>`` (as Nav2's
    launch files root a params file in the namespace: one file for the whole fleet). The
    plant's noise seed is ``seed`` (or the files' ``noise_seed``) + i.
    """
    preset = presets[(i - 1) % len(presets)] if presets else None
    files = (preset_files(preset) if preset else [str(default_params_file())]) + [
        str(config_file('fleet.yaml'))] + list(params_files or [])
    values = node_values(files, NODES, namespace=f'agv{i}', bare_in_namespace=True)
    base = int(values.get('noise_seed', 0)) if seed is None else seed
    values['noise_seed'] = base + i
    values['plant_preset'] = preset or 'ideal'
    return values


def worker(indices: List[int], params_of: Dict[int, Dict[str, Any]], spacing: float,
           timeout: float, executor: str = 'events',
           report: Optional[Callable[[List[Dict[str, Any]]], None]] = None
           ) -> List[Dict[str, Any]]:
    """
    Run the vehicles ``indices`` (1-based), with ``params_of[i]`` each; one result each.

    ``report`` gets the results before the teardown: destroying the nodes can deadlock inside
    Fast DDS (``nodes.common.teardown_watchdog``), so the teardown runs under a watchdog that
    ends the process after ``common.TEARDOWN_TIMEOUT`` s (exit 1, tracebacks on stderr).
    """
    import numpy as np
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import ExternalShutdownException
    from rclpy.task import Future
    from ..nodes.system import build_system, ended
    from ..nodes.common import frozen_heap, make_executor, teardown_watchdog
    ctx = Context()
    rclpy.init(context=ctx)
    ex = make_executor(executor, ctx)
    systems = []
    for i in indices:
        p = params_of[i]
        systems.append(build_system(ctx, 'paper-consistent', p, namespace=f'agv{i}',
                                    publish_clock=False, sim_time=False,
                                    offset=(spacing * (i - 1), 0.0), start_delay=1.0,
                                    route=p.get('route_file') or None))
    for s in systems:
        for n in s.nodes:
            ex.add_node(n)
    sq = [0.0] * len(systems)
    count = [0] * len(systems)
    done = Future()

    def sample() -> None:
        """Add up each vehicle's tracking error (at 20 Hz); end the run when all are done."""
        for k, s in enumerate(systems):
            ref = s.controller.supervisor.reference  # the plan as tracked
            if ref is None:
                continue
            tt = (s.plant.sim_ns - s.controller.start_ns) * 1e-9  # plant.q's instant
            if 0.0 <= tt <= ref.duration:
                z = ref.sample(tt).z
                q = s.plant.q
                sq[k] += (q[0] - z[0]) ** 2 + (q[1] - z[1]) ** 2
                count[k] += 1
        if not done.done() and all(ended(s) for s in systems):
            done.set_result(True)

    # (the executor spins in C++ between two samples, not back in Python after every event)
    timer = systems[0].trajectory.create_timer(0.05, sample)
    try:
        with frozen_heap():  # no full collection walks the vehicles mid-run
            try:
                ex.spin_until_future_complete(done, timeout_sec=timeout)
            except (KeyboardInterrupt, ExternalShutdownException):
                pass  # Ctrl-C: report the vehicles as they are
        systems[0].trajectory.destroy_timer(timer)
        out = []
        for k, (i, s) in enumerate(zip(indices, systems)):
            ref = s.trajectory.reference
            end = ref.sample(ref.duration).z
            q = s.plant.q
            out.append({'namespace': f'/agv{i}', 'plant': params_of[i]['plant_preset'],
                        'trigger': params_of[i].get('trigger', 'timer'),
                        'goal_error': float(math.hypot(q[0] - end[0], q[1] - end[1])),
                        'position_rms': float(np.sqrt(sq[k] / count[k])) if count[k] else None,
                        'missed_periods': s.controller.missed_periods,
                        'missed_at': [list(m) for m in s.controller.missed_log],
                        'status': s.controller.supervisor.status.message,
                        'reached': s.controller.supervisor.status.message.startswith(
                            'goal reached')})
        if report is not None:
            report(out)
        return out
    finally:
        for s in systems:
            try:
                s.controller.stop()  # (a zero command first, before anything can hang)
            except RuntimeError:  # the context is already shut down (SIGINT)
                pass
        with teardown_watchdog(common.TEARDOWN_TIMEOUT):
            for s in systems:
                s.destroy()
            ex.shutdown()
            rclpy.try_shutdown(context=ctx)


#: The topics of each vehicle the fleet's recorder takes (relative to the namespace).
RECORDED = ('trailer/odom', 'tractor/odom', 'cmd_vel', 'reference/trajectory', 'reference/odom',
            'diagnostics')


def _start_recorder(out_dir: str, n: int) -> subprocess.Popen:
    """Start one recorder process for every vehicle's topics; wait until it subscribed."""
    topics = [f'/agv{i}/{t}' for i in range(1, n + 1) for t in RECORDED]
    proc = subprocess.Popen(
        [sys.executable, '-m', 'tractor_trailer_ros.nodes.recorder', '--ros-args',
         '-p', f'output_dir:={out_dir}', '-p', 'bag_name:=fleet',
         '-p', f"topics:=[{', '.join(topics)}]", '-p', 'discovery_period:=0.2',
         '-p', 'queue_size:=1000'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(1.0)  # (its subscriptions follow the publishers as they appear)
    return proc


#: The most vehicles one fleet runs (each is four nodes; the benchmarks go to 20 on 2 cores).
MAX_VEHICLES = 100


def _bounded(kind: type, lo: float, hi: float, unit: str = '') -> Callable[[str], Any]:
    """Return an argparse type: a finite ``kind`` in [lo, hi], else a line naming the range."""
    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
        if not (math.isfinite(value) and lo <= value <= hi):
            raise argparse.ArgumentTypeError(f'must be in [{lo:g}, {hi:g}]{unit}, got {text}')
        return value
    return parse


def _span(indices: List[int]) -> str:
    """Name a worker's vehicles briefly: '1-100' for a run of them, else the list."""
    if len(indices) > 3 and indices == list(range(indices[0], indices[-1] + 1)):
        return f'{indices[0]}-{indices[-1]}'
    return str(indices)


def build_parser() -> argparse.ArgumentParser:
    """Build the command-line parser."""
    p = argparse.ArgumentParser(prog='fleet', description=__doc__.splitlines()[1])
    p.add_argument('--vehicles', type=_bounded(int, 1, MAX_VEHICLES), default=3,
                   help=f'N (namespaces /agv1 ... /agvN), at most {MAX_VEHICLES}')
    p.add_argument('--processes', type=_bounded(int, 1, MAX_VEHICLES), default=None,
                   help='worker processes (default: one per CPU, at most N)')
    add_plant_arguments(p, 'plant presets, comma-separated, cycled over the vehicles '
                        '(e.g. realistic,stress; vehicle i: noise seed + i)', several=True)
    p.add_argument('--spacing', type=_bounded(float, 0.0, 1e4, ' m'), default=8.0,
                   help='east offset per vehicle (m)')
    p.add_argument('--timeout', type=_bounded(float, 0.1, 1e6, ' s'), default=120.0,
                   help='wall seconds')
    p.add_argument('--json', action='store_true')
    p.add_argument('--record', metavar='DIR', default=None,
                   help="record every vehicle's topics into one bag under DIR (analyze it with "
                   '--namespace /agv1 --namespace /agv2 ...)')
    p.add_argument('--executor', choices=common.EXECUTORS, default='events',
                   help="rclpy executor of each worker: 'events' (EventsExecutor, default) or "
                   "'single' (SingleThreadedExecutor)")
    p.add_argument('--worker', default=None, help=argparse.SUPPRESS)
    return p


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point of ``ros2 run tractor_trailer_ros fleet``."""
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        if args.vehicles < 1:
            raise ValueError('--vehicles must be at least 1')
        indices = ([int(v) for v in args.worker.split(',')] if args.worker is not None
                   else list(range(1, args.vehicles + 1)))
        params_of = {i: vehicle_params(i, args.plant, args.params_file, args.seed)
                     for i in indices}  # (every file read and checked before a worker starts)
    except (ConfigError, ValueError) as exc:
        print(f'fleet: error: {exc}', file=sys.stderr)
        return 1
    if args.worker is not None:  # one worker process: its vehicles' results as JSON
        def report(results: List[Dict[str, Any]]) -> None:
            print(json.dumps(results), flush=True)

        worker(indices, params_of, args.spacing, args.timeout, args.executor, report)
        return 0
    n_proc = max(1, min(args.vehicles, args.processes or os.cpu_count() or 1))
    groups = [list(range(k + 1, args.vehicles + 1, n_proc)) for k in range(n_proc)]
    base = [sys.executable, '-m', 'tractor_trailer_ros.apps.fleet']
    passed = list(sys.argv[1:] if argv is None else argv)
    recorder = _start_recorder(args.record, args.vehicles) if args.record else None
    t0 = time.monotonic()
    # the workers' output goes to files: a pipe read only at the end fills up with their logs
    # and stops a worker mid-run
    logs = [tempfile.TemporaryFile(mode='w+') for _ in groups]
    procs = [subprocess.Popen(base + passed + ['--worker', ','.join(map(str, g))],
                              stdout=log, stderr=subprocess.STDOUT, text=True)
             for g, log in zip(groups, logs)]
    results: List[Dict[str, Any]] = []
    failed, warnings = [], []
    # a worker's run ends at --timeout, its teardown within TEARDOWN_TIMEOUT
    deadline = t0 + args.timeout + 2 * common.TEARDOWN_TIMEOUT + 30.0
    interrupted = False
    for proc, g, log in zip(procs, groups, logs):
        killed = False
        while True:
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                killed = True
            except KeyboardInterrupt:  # Ctrl-C: the workers stop, report and tear down
                interrupted = True
                deadline = min(deadline, time.monotonic() + common.TEARDOWN_TIMEOUT + 5.0)
                for other in procs:
                    if other.poll() is None:
                        other.send_signal(signal.SIGINT)
                continue
            break
        log.seek(0)
        out = log.read()
        log.close()
        lines = [ln for ln in out.splitlines() if ln.startswith('[{')]
        if not lines:
            why = (f'killed {deadline - t0:.1f} s after the start (--timeout {args.timeout:g} s '
                   'and its teardown): it had not finished' if killed else
                   f"exit {proc.returncode}: {(out.strip().splitlines() or [''])[-1]}")
            failed.append(f'worker of vehicles {_span(g)}: {why}')
            continue
        results += json.loads(lines[-1])
        if proc.returncode != 0:  # its results came; then its teardown failed or hung
            warnings.append(f'worker of vehicles {_span(g)}: exit {proc.returncode} after its '
                            'results '
                            '(teardown)')
    if interrupted:
        failed.append('interrupted (SIGINT): the results of the vehicles so far')
    wall = time.monotonic() - t0
    bag = None
    if recorder is not None:
        recorder.send_signal(signal.SIGINT)
        rec_out, _ = recorder.communicate(timeout=60)
        found = [ln.split('bag closed: ', 1)[1].strip() for ln in rec_out.splitlines()
                 if 'bag closed: ' in ln]
        bag = found[-1] if found else None
        if bag is None:
            failed.append(f"recorder: {(rec_out.strip().splitlines() or [''])[-1]}")
    cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
    results.sort(key=lambda r: int(r['namespace'][4:]))
    summary = {'vehicles': results, 'processes': n_proc, 'wall_time': wall,
               'cpu_time': cpu.ru_utime + cpu.ru_stime, 'errors': failed,
               'warnings': warnings, 'bag': bag}
    if args.json:
        print(json.dumps(summary))
    else:
        for r in results:
            rms = 'n/a' if r['position_rms'] is None else f"{1e3 * r['position_rms']:.1f} mm"
            print(f"{r['namespace']}: goal error {1e3 * r['goal_error']:.1f} mm, position RMS "
                  f"{rms}, {r['missed_periods']} control periods missed, {r['status']}")
        for f in failed:
            print(f'fleet: error: {f}', file=sys.stderr)
        for w in warnings:
            print(f'fleet: warning: {w}', file=sys.stderr)
        print(f'{len(results)} vehicles in {n_proc} processes, {wall:.1f} s wall, '
              f"{summary['cpu_time']:.1f} s CPU" + (f', bag: {bag}' if bag else ''))
    ok = not failed and len(results) == args.vehicles and all(r['reached'] for r in results)
    return 130 if interrupted else 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
