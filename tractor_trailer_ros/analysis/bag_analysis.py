"""Offline analysis of a recorded run: align trailer/odom with the plan, compute Table 3."""

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from ..bag.columns import OdometryColumns, TwistColumns
from ..bag.reader import BagContents, BagError, Odom, read_bag
from ..core.metrics import tracking_errors, TrackingSeries
from ..decoding import stamp_ns, trajectory_from_msg

DEFAULT_TOPICS = {'trailer': 'trailer/odom', 'tractor': 'tractor/odom',
                  'trajectory': 'reference/trajectory', 'active': 'reference/active',
                  'reference': 'reference/odom', 'cmd': 'cmd_vel', 'diagnostics': 'diagnostics',
                  'joints': 'joint_states'}
#: The limits the controller reports on diagnostics (the values in force, set at run time too).
LIMITS = ('v_max', 'omega_max')


def vehicle_namespaces(topics: List[str], trailer: str = DEFAULT_TOPICS['trailer']
                       ) -> List[str]:
    """Return the namespaces ('' for none) under which ``topics`` hold a trailer's odometry."""
    tail = '/' + trailer.strip('/')
    return sorted({t[:-len(tail)] for t in topics if t.endswith(tail)})


@dataclass
class Analysis:
    """Aligned series, the inputs over time, metrics and notes of one bag."""

    series: TrackingSeries
    errors: Dict[str, Dict[str, float]]
    cmd_t: np.ndarray
    cmd_v: np.ndarray
    cmd_omega: np.ndarray
    hitch_length: Optional[float]
    notes: List[str] = field(default_factory=list)
    complete: bool = True
    #: The law named on the controller's diagnostics (None: no diagnostics in the bag).
    controller: Optional[str] = None
    #: Each limit of ``LIMITS`` as reported over time: (s on the plan's axis, value) pairs.
    limits: Dict[str, List[Tuple[float, float]]] = field(default_factory=dict)
    #: The analysis window (s on the plan's axis).
    window: Tuple[float, float] = (0.0, 0.0)
    #: The largest |position| (rad) of each joint on joint_states in the window, by name: every
    #: hitch of a tugger train (``hitch_joint_1 ... _N``); empty without joint_states.
    max_hitch_angles: Dict[str, float] = field(default_factory=dict)


def _stamp(msg: Any) -> int:
    return msg.stamp_ns if isinstance(msg, Odom) else stamp_ns(msg)


def odometry_arrays(msgs: Any) -> Dict[str, np.ndarray]:
    """Return stamps (ns), x, y, vx of Odometry messages in bag order (columns or decoded)."""
    if isinstance(msgs, OdometryColumns):
        c = msgs.cols
        return {'stamp': c['stamp_ns'], 'x': c['x'], 'y': c['y'], 'vx': c['vx']}
    ms = [m for _, m in msgs]
    return {'stamp': np.array([_stamp(m) for m in ms], dtype=np.int64),
            'x': np.array([m.x for m in ms], dtype=float),
            'y': np.array([m.y for m in ms], dtype=float),
            'vx': np.array([m.vx for m in ms], dtype=float)}


def _last_per_stamp(a: Dict[str, np.ndarray]) -> np.ndarray:
    """Return the indices of the last message of each distinct stamp, sorted by stamp."""
    rev = a['stamp'][::-1]
    _, first_rev = np.unique(rev, return_index=True)
    return len(rev) - 1 - first_rev


def hitch_length_from(contents: BagContents, names: Dict[str, str]) -> Optional[float]:
    """Recover d from the distance between tractor and trailer poses at the same stamp."""
    tractor = contents.messages.get(names['tractor'], [])
    trailer = contents.messages.get(names['trailer'], [])
    if not len(tractor) or not len(trailer):
        return None
    ta, ka = odometry_arrays(tractor), odometry_arrays(trailer)
    last = _last_per_stamp(ta)
    hit = np.flatnonzero(np.isin(ka['stamp'], ta['stamp'][last]))
    if not len(hit):
        return None
    i = int(hit[0])
    j = int(last[np.searchsorted(ta['stamp'][last], ka['stamp'][i])])
    return float(np.hypot(ka['x'][i] - ta['x'][j], ka['y'][i] - ta['y'][j]))


def _retimed_note(published: Any, tracked: Any, start_ns: int) -> List[str]:
    """Say how the tracked plan's timing differs from the published one (late start, slowed)."""
    try:
        ref, pub_ns = trajectory_from_msg(published)
    except ValueError:
        return []
    out = []
    if abs(start_ns - pub_ns) > 1e6:
        out.append(f'the controller started the plan {(start_ns - pub_ns) * 1e-9:.2f} s after '
                   'its published start (it arrived late)')
    if tracked.duration > ref.duration * (1.0 + 1e-6):
        out.append(f'the controller ran the plan {tracked.duration / ref.duration:.2f} times '
                   'slower (fit_plan)')
    return out


def diagnostics_of(msgs: Any, origin_ns: int) -> Tuple[Optional[str], Dict[str, list]]:
    """Return the controller's law and its limits over time from its DiagnosticArray messages."""
    law: Optional[str] = None
    limits: Dict[str, list] = {k: [] for k in LIMITS}
    for _, msg in msgs:
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if 'controller' not in values:
                continue
            law = values['controller']
            t = (stamp_ns(msg) - origin_ns) * 1e-9
            for k in LIMITS:
                try:
                    limits[k].append((t, float(values[k])))
                except (KeyError, ValueError):
                    pass
    return law, {k: v for k, v in limits.items() if v}


def _against_plan(plans: Any, topic: str, trajs: Any, d: Optional[float], stamps: np.ndarray,
                  t_start: Optional[float], t_end: Optional[float], notes: List[str]) -> tuple:
    """Sample the last plan at ``stamps``: (keep, t, x, y, v_K, v, origin ns, window s)."""
    if len(plans) > 1:
        notes.append(f'{len(plans)} plans on {topic} (restarts): using the last')
    try:
        ref, start_ns = trajectory_from_msg(plans[-1][1])
    except ValueError as exc:
        raise BagError(f'{topic}: {exc}') from None
    if trajs is not plans and len(trajs):
        notes.extend(_retimed_note(trajs[-1][1], ref, start_ns))
    if d is None:
        raise BagError('hitch length unknown: pass --hitch-length')
    tau = (stamps - start_ns) * 1e-9
    lo = 0.0 if t_start is None else t_start
    hi = ref.duration if t_end is None else t_end
    keep = (tau >= lo - 1e-9) & (tau <= hi + 1e-9)
    states = [ref.state(float(s), d) for s in tau[keep]]
    xr, yr, vkr, vr = (np.array([getattr(s, k) for s in states])
                       for k in ('x', 'y', 'v_trailer', 'v'))
    return keep, tau[keep], xr, yr, vkr, vr, start_ns, (lo, hi)


def _against_samples(refs: Any, stamps: np.ndarray, t_start: Optional[float],
                     t_end: Optional[float]) -> tuple:
    """Interpolate reference/odom at ``stamps``; return as ``_against_plan`` does."""
    ra = odometry_arrays(refs)
    o = np.argsort(ra['stamp'])
    rs = ra['stamp'][o]
    t0 = int(rs[0])
    tau = (stamps - t0) * 1e-9
    keep = (stamps >= rs[0]) & (stamps <= rs[-1])
    if t_start is not None:
        keep &= tau >= t_start
    if t_end is not None:
        keep &= tau <= t_end
    xr, yr, vkr = (np.interp(stamps[keep], rs, ra[k][o]) for k in ('x', 'y', 'vx'))
    window = (t_start or 0.0, (rs[-1] - t0) * 1e-9 if t_end is None else t_end)
    return keep, tau[keep], xr, yr, vkr, vkr, t0, window


def joint_maxima(msgs: Any, origin_ns: int, window: Tuple[float, float]) -> Dict[str, float]:
    """Return the largest |position| (rad) of each joint of ``msgs`` stamped in ``window`` (s)."""
    out: Dict[str, float] = {}
    lo, hi = window
    for _, msg in msgs:
        t = (stamp_ns(msg) - origin_ns) * 1e-9
        if not lo <= t <= hi:
            continue
        for name, value in zip(msg.name, msg.position):
            if np.isfinite(value):
                out[name] = max(out.get(name, 0.0), abs(float(value)))
    return out


def _commands(cmds: Any, origin_ns: int) -> tuple:
    """Return (t in s from ``origin_ns``, v, omega) of the recorded cmd_vel."""
    if isinstance(cmds, TwistColumns):
        t = cmds.times.astype(float)
        v, w = cmds.cols['linear'][:, 0], cmds.cols['angular'][:, 2]
    else:
        t = np.array([t for t, _ in cmds], dtype=float)
        tw = [m.twist if hasattr(m, 'header') else m for _, m in cmds]
        v = np.array([m.linear.x for m in tw])
        w = np.array([m.angular.z for m in tw])
    return (t - origin_ns) * 1e-9, v, w


def analyze(path: str, topics: Optional[Dict[str, str]] = None, t_start: Optional[float] = None,
            t_end: Optional[float] = None, hitch_length: Optional[float] = None) -> Analysis:
    """
    Read the bag at ``path`` and compute the Table-3 metrics.

    Samples are the trailer/odom messages; the reference is evaluated at their stamps from the
    plan the controller tracked, reference/active (its start and times as tracked), else from
    reference/trajectory (exact), or interpolated from reference/odom when the bag has no plan.
    The default window is the trajectory's [start, start + duration]; ``t_start``/``t_end`` (s
    from the trajectory start) narrow it. ``hitch_length`` (m) defaults to the one in the bag.
    Every time of the result is in s on the plan's axis (from its start).
    """
    names = dict(DEFAULT_TOPICS)
    names.update(topics or {})
    names = {k: v if v.startswith('/') else '/' + v for k, v in names.items()}
    contents = read_bag(path, names.values())
    notes = list(contents.notes)
    trailer = contents.messages[names['trailer']]
    if not len(trailer):
        raise BagError(f"{path}: no messages on {names['trailer']}"
                       + ('' if contents.complete else ' (the bag is cut off before any)'))
    trajs = contents.messages[names['trajectory']]
    active = contents.messages.get(names['active'], [])
    refs = contents.messages[names['reference']]
    if not len(trajs) and not len(refs):
        raise BagError(f"{path}: neither {names['trajectory']} nor {names['reference']} "
                       'was recorded')
    d = hitch_length or hitch_length_from(contents, names)
    ka = odometry_arrays(trailer)
    order = np.argsort(ka['stamp'], kind='stable')
    stamps = ka['stamp'][order]
    x, y, v_k = ka['x'][order], ka['y'][order], ka['vx'][order]
    tractor = contents.messages[names['tractor']]
    if len(tractor):
        ta = odometry_arrays(tractor)
        last = _last_per_stamp(ta)
        v = np.interp(stamps, ta['stamp'][last], ta['vx'][last])
    else:
        v = np.full(len(stamps), np.nan)
        notes.append(f"no {names['tractor']}: tractor speed error not available")
    if len(trajs) or len(active):
        plans, topic = (active, names['active']) if len(active) else (trajs, names['trajectory'])
        keep, t_rel, xr, yr, vkr, vr, origin, window = _against_plan(
            plans, topic, trajs, d, stamps, t_start, t_end, notes)
    else:
        notes.append(f"no {names['trajectory']}: reference interpolated from {names['reference']}")
        keep, t_rel, xr, yr, vkr, vr, origin, window = _against_samples(
            refs, stamps, t_start, t_end)
    if not keep.any():
        raise BagError(f'{path}: no trailer/odom samples inside the analysis window')
    series = TrackingSeries(t_rel, x[keep], y[keep], xr, yr, v_k[keep], vkr, v[keep], vr)
    cmd_t, cmd_v, cmd_w = _commands(contents.messages[names['cmd']], origin)
    law, limits = diagnostics_of(contents.messages.get(names['diagnostics'], []), origin)
    joints = joint_maxima(contents.messages.get(names['joints'], []), origin, window)
    if len(joints) > 1:
        notes.append(f"{len(joints)} hitch joints on {names['joints']} (a train): the "
                     f'tractor speed reference is that of one trailer of d = {d:g} m, not of '
                     'the train')
    return Analysis(series, tracking_errors(series), cmd_t, cmd_v, cmd_w, d, notes,
                    contents.complete, law, limits, window, joints)
