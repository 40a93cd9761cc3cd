"""
A message published as bytes: serialized once, then only its numbers rewritten in place.

A publisher's messages on the control loop keep their layout from period to period (the same
frame names, the same joint names, one transform per body); only the stamp and a few float64
fields change. :class:`PackedMessage` serializes a prototype once with rclpy, finds where each
changing field lies in the bytes (by writing a unique marker value into it), and from then on
packs the new values there: a few microseconds, where filling the message and letting rclpy
serialize it takes tens (``bench/bench_nodes.py``). Subscribers receive an ordinary message.
"""

import struct
from typing import Any, List, Sequence, Tuple

from rclpy.serialization import serialize_message

from .conversions import make_odometry, ns_to_time

_F64 = struct.Struct('<d')
_TIME = struct.Struct('<iI')
#: Marker stamp: written into each stamp slot to find it (sec, nanosec).
_MARK_SEC, _MARK_NSEC = 1_734_517_931, 987_654_321


def _resolve(msg: Any, path: str) -> Tuple[Any, str]:
    """Return (the object holding the last attribute of ``path``, that attribute's name)."""
    *parents, last = path.split('.')
    obj = msg
    for part in parents:
        if part.endswith(']'):
            name, index = part[:-1].split('[')
            obj = getattr(obj, name)[int(index)]
        else:
            obj = getattr(obj, part)
    return obj, last


class PackedMessage:
    """
    The serialized bytes of ``prototype``, with ``stamps`` and ``fields`` rewritable.

    ``stamps``: paths of builtin_interfaces/Time fields (``'header.stamp'``,
    ``'transforms[1].header.stamp'``); ``fields``: paths of float64 fields
    (``'pose.pose.position.x'``); a sequence element as ``'position[0]'``. ``pack`` takes the
    stamps' common time (ns) and the fields' values in that order, and returns the bytes to
    ``publish``.
    """

    def __init__(self, prototype: Any, stamps: Sequence[str], fields: Sequence[str]) -> None:
        for path in stamps:
            obj, name = _resolve(prototype, path)
            stamp = getattr(obj, name)
            stamp.sec, stamp.nanosec = _MARK_SEC, _MARK_NSEC
        for k, path in enumerate(fields):
            obj, name = _resolve(prototype, path)
            if name.endswith(']'):
                seq, index = name[:-1].split('[')
                getattr(obj, seq)[int(index)] = self._mark(k)
            else:
                setattr(obj, name, self._mark(k))
        raw = serialize_message(prototype)
        self._buf = bytearray(raw)
        self._stamp_at = self._find(raw, _TIME.pack(_MARK_SEC, _MARK_NSEC), len(stamps),
                                    'stamp')
        self._field_at: List[int] = []
        for k, path in enumerate(fields):
            (pos,) = self._find(raw, _F64.pack(self._mark(k)), 1, path)
            self._field_at.append(pos)

    @staticmethod
    def _mark(k: int) -> float:
        return -7.25e-300 * (k + 3)  # (no real value; distinct per field)

    @staticmethod
    def _find(raw: bytes, pattern: bytes, count: int, what: str) -> List[int]:
        found, pos = [], raw.find(pattern)
        while pos >= 0:
            found.append(pos)
            pos = raw.find(pattern, pos + 1)
        if len(found) != count:
            raise ValueError(f'{what}: found {len(found)} times in the serialized message, '
                             f'expected {count}')
        return found

    def pack(self, stamp_ns: int, *values: float) -> bytes:
        """Return the bytes: every stamp at ``stamp_ns`` (ns), the fields at ``values``."""
        buf = self._buf
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        for pos in self._stamp_at:
            _TIME.pack_into(buf, pos, sec, nsec)
        for pos, v in zip(self._field_at, values):
            _F64.pack_into(buf, pos, v)
        return bytes(buf)


def odometry_packer(frame_id: str, child_frame_id: str) -> PackedMessage:
    """Return the PackedMessage of a planar Odometry: pack(stamp, x, y, qz, qw, vx, wz)."""
    prototype = make_odometry(ns_to_time(0), frame_id, child_frame_id, 0.0, 0.0, 0.0, 0.0, 0.0)
    return PackedMessage(prototype, ['header.stamp'], [
        'pose.pose.position.x', 'pose.pose.position.y', 'pose.pose.orientation.z',
        'pose.pose.orientation.w', 'twist.twist.linear.x', 'twist.twist.angular.z'])
