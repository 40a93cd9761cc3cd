"""
CDR bytes of the control loop's messages, read (and the diagnostics written) without objects.

rclpy turns every message it delivers into nested Python objects: an Odometry is eleven
constructors (header, pose, covariances, twist, ...), about 40 us, more than the control law.
The nodes take their odometry and cmd_vel as serialized bytes (``raw=True``) and read the few
numbers they use here, from the layout of XCDR1 (what rmw_fastrtps and rmw_cyclonedds send):
a 4-byte encapsulation header, then each field aligned to its size counted from after that
header; a string is a uint32 length (with its NUL) and the bytes. Big-endian data (never sent
by either on x86 or ARM) and anything malformed raise :class:`CdrError`. The bag reader uses
the same decoder. ``encode_diagnostics`` writes the controller's DiagnosticArray the same way
(padding zeroed). Imports no message package.
"""

from collections import namedtuple
import struct
from typing import Any, List, Optional, Sequence, Tuple

_TIME = struct.Struct('<iI')
_U32 = struct.Struct('<I')
_POSE = struct.Struct('<7d')
_TWIST = struct.Struct('<6d')
_ODOM_TAIL = 8 * (7 + 36 + 6 + 36)  # pose, covariance, twist, covariance (float64)
#: The longest frame name taken (bytes); a longer one is no frame name but corrupt data.
MAX_STRING = 4096

#: The fields of a nav_msgs/Odometry that the package uses (SI units, stamp in ns).
Odom = namedtuple('Odom', 'stamp_ns frame_id child_frame_id x y z qx qy qz qw vx vy vz wx wy wz')


class CdrError(ValueError):
    """Bytes that are no little-endian XCDR1 message of the expected type."""


def _body(raw: Any) -> memoryview:
    if len(raw) < 4 or raw[0] != 0 or raw[1] not in (0, 1):
        raise CdrError('no CDR encapsulation header')
    if raw[1] != 1:
        raise CdrError('big-endian CDR')
    return memoryview(raw)[4:]


def _string(b: memoryview, pos: int) -> Tuple[str, int]:
    """Read the string at ``pos`` (aligned to 4 first); return it and the position after it."""
    pos = (pos + 3) & ~3
    if pos + 4 > len(b):
        raise CdrError('truncated string length')
    (n,) = _U32.unpack_from(b, pos)
    if n == 0:  # (some writers send an empty string as length 0, no NUL)
        return '', pos + 4
    if n > MAX_STRING or pos + 4 + n > len(b) or b[pos + 3 + n] != 0:
        raise CdrError(f'bad string of length {n}')
    try:
        text = bytes(b[pos + 4:pos + 3 + n]).decode()
    except UnicodeDecodeError:
        raise CdrError('string is not UTF-8') from None
    return text, pos + 4 + n


def decode_odometry(raw: Any) -> Odom:
    """Decode a nav_msgs/Odometry into an Odom, skipping the covariances; CdrError if bad."""
    b = _body(raw)
    if len(b) < 8:
        raise CdrError('truncated header')
    sec, nsec = _TIME.unpack_from(b, 0)
    frame, pos = _string(b, 8)
    child, pos = _string(b, pos)
    pos = (pos + 7) & ~7
    if pos + _ODOM_TAIL > len(b):
        raise CdrError(f'Odometry of {len(raw)} bytes is truncated')
    pose = _POSE.unpack_from(b, pos)
    twist = _TWIST.unpack_from(b, pos + 8 * (7 + 36))
    return Odom(sec * 1_000_000_000 + nsec, frame, child, *pose, *twist)


def decode_twist(raw: Any, stamped: bool) -> Tuple[Optional[int], float, float]:
    """
    Decode a geometry_msgs/Twist (or TwistStamped): (stamp ns or None, linear.x, angular.z).

    CdrError if the bytes are not one.
    """
    b = _body(raw)
    stamp = None
    pos = 0
    if stamped:
        if len(b) < 8:
            raise CdrError('truncated header')
        sec, nsec = _TIME.unpack_from(b, 0)
        stamp = sec * 1_000_000_000 + nsec
        _, pos = _string(b, 8)
        pos = (pos + 7) & ~7
    if pos + 48 > len(b):
        raise CdrError(f"{'TwistStamped' if stamped else 'Twist'} of {len(raw)} bytes is "
                       'truncated')
    lx, _, _, _, _, az = _TWIST.unpack_from(b, pos)
    return stamp, lx, az


def _put_string(out: bytearray, text: str) -> None:
    """Append ``text`` as an XCDR1 string (aligned to 4: length with its NUL, UTF-8, NUL)."""
    out.extend(b'\0' * (-len(out) % 4))
    data = text.encode()
    out.extend(_U32.pack(len(data) + 1))
    out.extend(data)
    out.append(0)


def encode_diagnostics(stamp_ns: int, statuses: Sequence[Tuple[int, str, str, str,
                                                               Sequence[Tuple[str, str]]]],
                       frame_id: str = '') -> bytes:
    """
    Serialize a diagnostic_msgs/DiagnosticArray as rclpy would, without message objects.

    ``statuses``: (level, name, message, hardware_id, [(key, value), ...]) each; the header
    at ``stamp_ns`` (ns) in ``frame_id``. Building the message (a KeyValue per value) and
    letting rclpy serialize it costs about three times as much and touches far more code.
    """
    out = bytearray(b'\0\x01\0\0')  # little-endian CDR
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    out.extend(_TIME.pack(sec, nsec))
    _put_string(out, frame_id)
    out.extend(b'\0' * (-len(out) % 4))
    out.extend(_U32.pack(len(statuses)))
    for level, name, message, hardware_id, values in statuses:
        out.append(int(level))
        for text in (name, message, hardware_id):
            _put_string(out, text)
        out.extend(b'\0' * (-len(out) % 4))
        out.extend(_U32.pack(len(values)))
        for key, value in values:
            _put_string(out, key)
            _put_string(out, value)
    return bytes(out)


# -- trajectory_msgs/MultiDOFJointTrajectory: the plan, up to 10^5 knots ---------------------
_D7 = struct.Struct('<7d')
_D6 = struct.Struct('<6d')
_XY = struct.Struct('<2d')

#: A plan as arrays: stamp (ns), frame, joint names, times (s), transforms (n, 7: x y z qx qy
#: qz qw), velocities and accelerations (n, 6 each: linear, angular; zero where absent).
Plan = namedtuple('Plan', 'stamp_ns frame_id joint_names times transforms velocities '
                  'accelerations')


def _align(pos: int, size: int) -> int:
    return (pos + size - 1) & ~(size - 1)


def _count(b: memoryview, pos: int, what: str, limit: int) -> Tuple[int, int]:
    pos = _align(pos, 4)
    if pos + 4 > len(b):
        raise CdrError(f'truncated {what} count')
    (n,) = _U32.unpack_from(b, pos)
    if n > limit:
        raise CdrError(f'{what}: {n} entries (at most {limit} taken)')
    return n, pos + 4


def trajectory_header(raw: Any) -> Tuple[int, str, list, int, int]:
    """
    Read a MultiDOFJointTrajectory up to its points: (stamp ns, frame, joints, point count, pos).

    Cheap whatever the size: a node can refuse a plan by its count before decoding it.
    """
    b = _body(raw)
    if len(b) < 8:
        raise CdrError('truncated header')
    sec, nsec = _TIME.unpack_from(b, 0)
    frame, pos = _string(b, 8)
    n_joints, pos = _count(b, pos, 'joint_names', 64)
    joints = []
    for _ in range(n_joints):
        name, pos = _string(b, pos)
        joints.append(name)
    n, pos = _count(b, pos, 'points', len(b) // 20 + 1)  # (a point takes 20 bytes at least)
    return sec * 1_000_000_000 + nsec, frame, joints, n, pos


def _point_layout(start: int) -> Tuple[List[int], List[int], int, int]:
    """
    Lay out a point of one transform, velocity and acceleration from ``start`` (body bytes).

    Return the offsets of the three counts and of their data, of time_from_start, and where
    the next point starts. (From a start aligned to 8 the next is aligned to 8 too: every
    point after the first lies at one stride.)
    """
    counts, data, pos = [], [], start
    for width in (56, 48, 48):
        pos = (pos + 3) & ~3
        counts.append(pos)
        pos = (pos + 4 + 7) & ~7
        data.append(pos)
        pos += width
    pos = (pos + 3) & ~3
    return counts, data, pos, pos + 8


def _regular_points(b: memoryview, pos: int, n: int) -> Optional[tuple]:
    """Return (times, transforms, velocities, accelerations) of regular points, else None."""
    import numpy as np
    first = (pos + 3) & ~3
    rest = _point_layout(first)[3]
    stride = _point_layout(rest)[3] - rest
    if n == 0 or rest + (n - 1) * stride > len(b):
        return None
    blocks = []
    for start, count in ((first, 1), (rest, n - 1))[:2 if n > 1 else 1]:
        counts, data, time_at, _ = _point_layout(start)

        def column(at: int, dtype: str, width: int = 0) -> Any:
            return _strided(b, at, count, stride, dtype, width, header=0)

        if not all(np.all(column(at, '<u4') == 1) for at in counts):
            return None
        blocks.append([column(time_at, '<i4') + column(time_at + 4, '<u4') * 1e-9]
                      + [column(at, '<f8', w) for at, w in zip(data, (7, 6, 6))])
    return tuple(np.concatenate(parts).astype(float) for parts in zip(*blocks))


def decode_trajectory(raw: Any, max_points: int) -> Plan:
    """
    Decode a MultiDOFJointTrajectory into arrays (first transform, velocity, acceleration).

    Points of one transform, velocity and acceleration each (what planners send) lie at one
    stride: read as strided arrays at once (10^5 points: milliseconds). Others: a pure-Python
    loop over the points (0.4 s for 10^5; it yields the GIL to the control thread, unlike
    rclpy's conversion, one C call for the whole message). CdrError if malformed or longer
    than ``max_points``.
    """
    stamp, frame, joints, n, pos = trajectory_header(raw)
    if n > max_points:
        raise CdrError(f'{n} points, more than max_plan_knots {max_points}')
    b = _body(raw)
    points = _regular_points(b, pos, n)
    return Plan(stamp, frame, joints, *(points if points is not None
                                        else _looped_points(b, pos, n)))


def _looped_points(b: memoryview, pos: int, n: int) -> tuple:
    """Return (times, transforms, velocities, accelerations) of any points, one by one."""
    import numpy as np
    size = len(b)
    times = np.empty(n)
    tf = np.zeros((n, 7))
    vel = np.zeros((n, 6))
    acc = np.zeros((n, 6))
    unpack_u32, d7, d6, tm = _U32.unpack_from, _D7.unpack_from, _D6.unpack_from, _TIME.unpack_from
    for i in range(n):
        for rows, unpack, width in ((tf, d7, 56), (vel, d6, 48), (acc, d6, 48)):
            pos = (pos + 3) & ~3
            if pos + 4 > size:
                raise CdrError(f'point {i} is truncated')
            (m,) = unpack_u32(b, pos)
            pos += 4
            if m:
                pos = (pos + 7) & ~7
                if pos + m * width > size:
                    raise CdrError(f'point {i} is truncated')
                rows[i] = unpack(b, pos)
                pos += m * width
            elif rows is tf:
                raise CdrError(f'trajectory point {i} has no transform')
        pos = (pos + 3) & ~3
        if pos + 8 > size:
            raise CdrError(f'point {i} is truncated')
        sec, nsec = tm(b, pos)
        pos += 8
        times[i] = sec + nsec * 1e-9
    return times, tf, vel, acc


def encode_trajectory(stamp_ns: int, frame_id: str, joint: str, times: Sequence[float],
                      transforms: Any, velocities: Any, accelerations: Any) -> bytes:
    """
    Serialize a MultiDOFJointTrajectory as rclpy would, from arrays.

    One transform, velocity and acceleration per point ((n, 7), (n, 6), (n, 6) arrays, as
    ``Plan``), times in s.

    About 100 times faster than building the message objects (1 ms a knot).
    """
    import numpy as np
    out = bytearray(b'\0\x01\0\0')
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    out.extend(_TIME.pack(sec, nsec))
    _put_string(out, frame_id)
    out.extend(b'\0' * (-len(out) % 4))
    out.extend(_U32.pack(1))
    _put_string(out, joint)
    out.extend(b'\0' * (-len(out) % 4))
    n = len(times)
    out.extend(_U32.pack(n))
    first = len(out) - 4  # (offsets in the body: XCDR1 aligns from its start)
    rest = _point_layout(first)[3]
    stride = _point_layout(rest)[3] - rest
    buf = _encoded(out, rest + (n - 1) * stride if n else first)
    secs, nsecs = _time_fields(times)
    columns = (np.asarray(transforms, dtype=float), np.asarray(velocities, dtype=float),
               np.asarray(accelerations, dtype=float))
    for start, rows in ((first, slice(0, 1)), (rest, slice(1, n))):
        count = len(secs[rows])
        if not count:
            continue
        counts, data, time_at, _ = _point_layout(start)
        for at in counts:
            _strided(buf, at, count, stride, '<u4')[:] = 1
        for at, col in zip(data, columns):
            _strided(buf, at, count, stride, '<f8', col.shape[1])[:] = col[rows]
        _strided(buf, time_at, count, stride, '<i4')[:] = secs[rows]
        _strided(buf, time_at + 4, count, stride, '<u4')[:] = nsecs[rows]
    return buf.tobytes()


def _encoded(head: bytearray, body_end: int) -> Any:
    """Return a zeroed uint8 array of a message of ``body_end`` body bytes, ``head`` first."""
    import numpy as np
    buf = np.zeros(4 + body_end, dtype=np.uint8)
    buf[:len(head)] = np.frombuffer(bytes(head), dtype=np.uint8)
    return buf


def _strided(buf: Any, at: int, count: int, stride: int, dtype: str, width: int = 0,
             header: int = 4) -> Any:
    """
    View ``count`` fields of ``dtype`` (``width`` float64s) at body offset ``at`` on.

    ``buf``: a whole message (its ``header`` bytes of encapsulation first), or a body (0).
    """
    import numpy as np
    shape, strides = ((count, width), (stride, 8)) if width else ((count,), (stride,))
    return np.ndarray(shape, dtype=dtype, buffer=buf, offset=header + at, strides=strides)


def _time_fields(times: Any) -> Tuple[Any, Any]:
    """Split durations (s) into builtin_interfaces/Duration (sec, nanosec) as rclpy would."""
    import numpy as np
    t = np.asarray(times, dtype=float)
    secs = np.floor(t)
    nsecs = np.rint((t - secs) * 1e9)
    carry = nsecs >= 1e9
    secs, nsecs = secs + carry, nsecs - 1e9 * carry
    return secs.astype(np.int64), nsecs.astype(np.int64)


def _pose_at(start: int, name: int) -> Tuple[int, int, int]:
    """Lay out a PoseStamped from ``start`` whose frame name takes ``name`` bytes with its NUL."""
    stamp_at = (start + 3) & ~3
    pose_at = (stamp_at + 12 + name + 7) & ~7
    return stamp_at, pose_at, pose_at + 56


def encode_path(stamp_ns: int, frame_id: str, stamps_ns: Sequence[int], poses: Any,
                offsets: Optional[list] = None) -> bytes:
    """
    Serialize a nav_msgs/Path: poses (n, 7: x y z qx qy qz qw), each stamped (ns).

    ``offsets``: a list to which the byte offset of every stamp is appended (the header's
    first), for ``restamp``. Written as strided arrays (10^5 poses: milliseconds; appending
    pose by pose held the GIL 20-30 ms whenever the buffer grew).
    """
    import numpy as np
    out = bytearray(b'\0\x01\0\0')
    where = offsets if offsets is not None else []
    where.append(len(out))
    out.extend(_TIME.pack(*divmod(int(stamp_ns), 1_000_000_000)))
    _put_string(out, frame_id)
    out.extend(b'\0' * (-len(out) % 4))
    n = len(stamps_ns)
    out.extend(_U32.pack(n))
    name = frame_id.encode()
    size = len(name) + 1
    first = len(out) - 4
    rest = _pose_at(first, size)[2]
    stride = _pose_at(rest, size)[2] - rest
    buf = _encoded(out, rest + (n - 1) * stride if n else first)
    stamps = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
    poses = np.asarray(poses, dtype=float).reshape(n, 7)
    text = np.frombuffer(name + b'\0', dtype=np.uint8)
    for start, rows in ((first, slice(0, 1)), (rest, slice(1, n))):
        count = len(stamps[rows])
        if not count:
            continue
        stamp_at, pose_at, _ = _pose_at(start, size)
        where.extend((4 + stamp_at + stride * np.arange(count)).tolist())
        _strided(buf, stamp_at, count, stride, '<i4')[:] = stamps[rows] // 1_000_000_000
        _strided(buf, stamp_at + 4, count, stride, '<u4')[:] = stamps[rows] % 1_000_000_000
        _strided(buf, stamp_at + 8, count, stride, '<u4')[:] = size
        for k, byte in enumerate(text):
            _strided(buf, stamp_at + 12 + k, count, stride, 'u1')[:] = byte
        _strided(buf, pose_at, count, stride, '<f8', 7)[:] = poses[rows]
    return buf.tobytes()


def restamp(raw: bytes, offsets: Any, stamps_ns: Any) -> bytes:
    """Return ``raw`` with the builtin_interfaces/Time at each byte offset set (ns), at once."""
    import numpy as np
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    both = np.empty((len(stamps), 2), dtype='<u4')
    both[:, 0] = (stamps // 1_000_000_000).astype('<i4').view('<u4')
    both[:, 1] = stamps % 1_000_000_000
    buf = np.frombuffer(bytearray(raw), dtype=np.uint8)
    at = np.asarray(offsets, dtype=np.int64)[:, None] + np.arange(8)
    buf[at] = both.view(np.uint8).reshape(-1, 8)
    return buf.tobytes()


def writable(raw: Any) -> bool:
    """Tell whether ``raw`` can be restamped in place (a bytearray, a writable memoryview)."""
    return isinstance(raw, bytearray) or (isinstance(raw, memoryview) and not raw.readonly)


def restamp_in_place(buf: Any, offset: int, stamp_ns: int) -> Any:
    """
    Set the builtin_interfaces/Time at byte ``offset`` of ``buf`` to ``stamp_ns`` (ns); return it.

    ``buf``: ``writable``. No copy (``restamp`` copies twice: 18 MB for a 10^5-knot plan took
    28 ms, the lock held).
    """
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    _TIME.pack_into(buf, offset, sec, nsec)
    return buf


def decode_path(raw: Any, max_poses: int) -> Tuple[int, str, Any]:
    """
    Decode a nav_msgs/Path: (stamp ns, frame, positions (n, 2) m); CdrError if malformed.

    The poses' own headers and orientations are skipped. Poses whose frame names are all as
    long (what planners send) lie at one stride: read as a strided array at once (10^5 poses:
    milliseconds); others in a pure-Python loop (it yields the GIL, unlike rclpy's conversion
    of 10^5 PoseStamped in one C call). More than ``max_poses`` poses are refused before any
    is read.
    """
    b = _body(raw)
    if len(b) < 8:
        raise CdrError('truncated header')
    sec, nsec = _TIME.unpack_from(b, 0)
    frame, pos = _string(b, 8)
    n, pos = _count(b, pos, 'poses', max_poses)
    xy = _regular_path(b, pos, n)
    if xy is None:
        xy = _looped_path(b, pos, n)
    return sec * 1_000_000_000 + nsec, frame, xy


def _pose_layout(b: memoryview, start: int) -> Optional[Tuple[int, int, int, int]]:
    """Return a PoseStamped's (frame name length's offset, that length, x's offset, end)."""
    at = ((start + 3) & ~3) + 8
    if at + 4 > len(b):
        return None
    (m,) = _U32.unpack_from(b, at)
    _, xy_at, end = _pose_at(start, m)
    return at, m, xy_at, end


def _regular_path(b: memoryview, pos: int, n: int) -> Optional[Any]:
    """Return the (n, 2) positions of a path whose poses lie at one stride, else None."""
    import numpy as np
    if n < 3:
        return None
    first = _pose_layout(b, pos)
    second = first and _pose_layout(b, first[3])
    third = second and _pose_layout(b, second[3])
    if not third:
        return None
    stride = second[3] - first[3]
    if (third[3] - second[3] != stride or stride % 8 or len({first[1], second[1], third[1]}) > 1
            or third[2] - second[3] != second[2] - first[3]
            or first[3] + (n - 1) * stride > len(b)):
        return None

    if not np.all(_strided(b, second[0], n - 1, stride, '<u4', header=0) == first[1]):
        return None
    return np.concatenate([_strided(b, first[2], 1, stride, '<f8', 2, header=0),
                           _strided(b, second[2], n - 1, stride, '<f8', 2, header=0)]
                          ).astype(float)


def _looped_path(b: memoryview, pos: int, n: int) -> Any:
    """Return the (n, 2) positions of any path's poses, one by one."""
    import numpy as np
    xy = np.empty((n, 2))
    size = len(b)
    unpack_u32 = _U32.unpack_from
    for i in range(n):
        pos = ((pos + 3) & ~3) + 8  # the pose's stamp
        if pos + 4 > size:
            raise CdrError(f'pose {i} is truncated')
        (m,) = unpack_u32(b, pos)  # its frame_id
        pos = (pos + 4 + m + 7) & ~7
        if pos + 56 > size:
            raise CdrError(f'pose {i} is truncated')
        xy[i] = _XY.unpack_from(b, pos)
        pos += 56
    return xy
