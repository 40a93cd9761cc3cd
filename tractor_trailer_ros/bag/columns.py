"""
Fast reading of long bags: one pass over the MCAP records, fixed-layout messages decoded in bulk.

A 1-hour, 100 Hz bag holds 360 000 messages per topic; decoding each one in Python dominates the
analysis. Here the MCAP file is scanned once (memory-mapped; uncompressed, zstd or lz4 chunks),
each wanted message is kept as an offset into one buffer, and the message types with a fixed
CDR layout are decoded with numpy in one go: nav_msgs/Odometry (header strings of any length,
then pose, covariance, twist, covariance) and geometry_msgs/Twist. Other types are deserialised
one by one with rosbags. The columns behave as the list of (receive time ns, message) that
``read_bag`` returns, so nothing downstream has to know.
"""

from dataclasses import dataclass
import mmap
from pathlib import Path
import struct
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

_MAGIC = b'\x89MCAP0\r\n'
_HEAD = struct.Struct('<BQ')
_MSG = struct.Struct('<HIQ')  # channel id, sequence, log time
_CHUNK = struct.Struct('<QQQI')
_U16 = struct.Struct('<H')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
ODOMETRY = 'nav_msgs/msg/Odometry'
TWIST = 'geometry_msgs/msg/Twist'
ODOM_FIELDS = ('x', 'y', 'z', 'qx', 'qy', 'qz', 'qw', 'vx', 'vy', 'vz', 'wx', 'wy', 'wz')


class ColumnsError(Exception):
    """The file is not something this reader handles; the caller takes the general path."""


def _string(buf: Any, pos: int) -> Tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    return bytes(buf[pos + 4:pos + 4 + n]).decode(), pos + 4 + n


@dataclass
class _Topic:
    msgtype: str
    msgdef: str
    times: List[int]
    offsets: List[int]
    lengths: List[int]
    buffer: int  # index into the buffers: all of one topic's messages in one buffer each


def _decompress(kind: str, data: Any, size: int) -> bytes:
    if kind == 'zstd':
        import zstandard
        return zstandard.ZstdDecompressor().decompress(bytes(data), max_output_size=size)
    if kind == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(bytes(data))
    raise ColumnsError(f'chunk compression {kind!r}')


def scan_mcap(path: Path, wanted: set) -> Tuple[Dict[str, '_Topic'], List[Any]]:
    """Index the wanted topics' messages of one MCAP file: times, offsets, lengths, buffers."""
    fh = open(path, 'rb')
    try:
        mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    finally:
        fh.close()
    if mm[:8] != _MAGIC:
        raise ColumnsError(f'{path.name}: not an MCAP file')
    buffers: List[Any] = [mm]
    schemas: Dict[int, Tuple[str, str]] = {}
    channels: Dict[int, Optional['_Topic']] = {}
    topics: Dict[str, _Topic] = {}

    def records(buf: Any, start: int, end: int, bi: int) -> None:
        pos = start
        head, msg = _HEAD.unpack_from, _MSG.unpack_from
        while pos + 9 <= end:
            op, ln = head(buf, pos)
            body = pos + 9
            if body + ln > end:
                raise ColumnsError('a record runs past the end: the file is cut off')
            if op == 0x05:
                cid, _, t = msg(buf, body)
                tp = channels.get(cid)
                if tp is not None:
                    if tp.buffer != bi:
                        raise ColumnsError('a topic spread over compressed chunks')
                    tp.times.append(t)
                    tp.offsets.append(body + 22)
                    tp.lengths.append(ln - 22)
            elif op == 0x06:
                if bi != 0:
                    raise ColumnsError('a chunk inside a chunk')
                _, _, size, _ = _CHUNK.unpack_from(buf, body)
                kind, p = _string(buf, body + 28)
                (rl,) = _U64.unpack_from(buf, p)
                if kind == '':
                    records(buf, p + 8, p + 8 + rl, bi)
                else:
                    buffers.append(_decompress(kind, buf[p + 8:p + 8 + rl], size))
                    records(buffers[-1], 0, len(buffers[-1]), len(buffers) - 1)
            elif op == 0x03:
                (sid,) = _U16.unpack_from(buf, body)
                name, p = _string(buf, body + 2)
                _, p = _string(buf, p)
                (n,) = _U32.unpack_from(buf, p)
                schemas[sid] = (name, bytes(buf[p + 4:p + 4 + n]).decode())
            elif op == 0x04:
                cid, sid = struct.unpack_from('<HH', buf, body)
                topic, _ = _string(buf, body + 4)
                if topic in wanted:
                    name, msgdef = schemas[sid]
                    if topic in topics and topics[topic].msgtype != name:
                        raise ColumnsError(f'{topic}: more than one type')
                    channels[cid] = topics.setdefault(topic, _Topic(name, msgdef, [], [], [],
                                                                    bi))
                else:
                    channels[cid] = None
            elif op == 0x02:  # footer
                return
            pos = body + ln

    records(mm, 8, len(mm), 0)
    return topics, buffers


def _gather(b: np.ndarray, offsets: np.ndarray, nbytes: int, dtype: str) -> np.ndarray:
    idx = offsets[:, None] + np.arange(nbytes)
    return b[idx].view(dtype)


def decode_odometry_columns(b: np.ndarray, offsets: np.ndarray) -> Dict[str, Any]:
    """Decode the little-endian CDR Odometry messages at ``offsets`` of ``b`` (uint8)."""
    if len(offsets) and not np.all(b[offsets + 1] == 1):
        raise ColumnsError('big-endian CDR')
    base = offsets + 4
    sec = _gather(b, base, 4, '<i4')[:, 0].astype(np.int64)
    nsec = _gather(b, base + 4, 4, '<u4')[:, 0].astype(np.int64)
    n1 = _gather(b, base + 8, 4, '<u4')[:, 0].astype(np.int64)
    pos = (12 + n1 + 3) & ~3
    n2 = _gather(b, base + pos, 4, '<u4')[:, 0].astype(np.int64)
    pose_at = base + ((pos + 4 + n2 + 7) & ~7)
    pose = _gather(b, pose_at, 56, '<f8')
    twist = _gather(b, pose_at + 8 * (7 + 36), 48, '<f8')
    cols: Dict[str, Any] = {'stamp_ns': sec * 1_000_000_000 + nsec}
    for i, name in enumerate(ODOM_FIELDS[:7]):
        cols[name] = pose[:, i]
    for i, name in enumerate(ODOM_FIELDS[7:]):
        cols[name] = twist[:, i]

    def strings(at: np.ndarray, n: np.ndarray) -> List[str]:
        if len(n) == 0:
            return []
        if np.all(n == n[0]):
            rows = _gather(b, at, int(n[0]) - 1, 'u1') if n[0] > 1 else np.zeros((len(n), 0))
            if np.all(rows == rows[:1]):
                return [bytes(rows[0].astype(np.uint8)).decode()] * len(n)
        return [bytes(b[a:a + k - 1]).decode() for a, k in zip(at, n)]

    cols['frame_id'] = strings(base + 12, n1)
    cols['child_frame_id'] = strings(base + pos + 4, n2)
    return cols


def decode_twist_columns(b: np.ndarray, offsets: np.ndarray) -> Dict[str, Any]:
    """Decode little-endian CDR Twist messages: six float64 after the encapsulation header."""
    if len(offsets) and not np.all(b[offsets + 1] == 1):
        raise ColumnsError('big-endian CDR')
    v = _gather(b, offsets + 4, 48, '<f8')
    return {'linear': v[:, 0:3], 'angular': v[:, 3:6]}


class _Columns(Sequence):
    """Messages of one topic as arrays (``cols``), and as the list of (t_ns, message)."""

    def __init__(self, times: np.ndarray, cols: Dict[str, Any]) -> None:
        self.times = times
        self.cols = cols

    def __len__(self) -> int:
        return len(self.times)

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        i = range(len(self))[i]
        return int(self.times[i]), self._message(i)

    def _message(self, i: int) -> Any:  # pragma: no cover - interface
        raise NotImplementedError


class OdometryColumns(_Columns):
    """Odometry: stamp_ns, frame ids, pose and twist columns; ``make`` builds one message."""

    def __init__(self, times: np.ndarray, cols: Dict[str, Any], make: Callable) -> None:
        super().__init__(times, cols)
        self._make = make

    def _message(self, i: int) -> Any:
        c = self.cols
        return self._make(int(c['stamp_ns'][i]), c['frame_id'][i], c['child_frame_id'][i],
                          *(float(c[f][i]) for f in ODOM_FIELDS))


class TwistColumns(_Columns):
    """Twist: ``linear`` and ``angular`` (n, 3) columns."""

    def _message(self, i: int) -> Any:
        lin, ang = self.cols['linear'][i], self.cols['angular'][i]
        return _Twist(_Vec(*map(float, lin)), _Vec(*map(float, ang)))


@dataclass(frozen=True)
class _Vec:
    x: float
    y: float
    z: float


@dataclass(frozen=True)
class _Twist:
    linear: _Vec
    angular: _Vec


def read_columns(files: Sequence[Path], wanted: set,
                 deserialize: Callable[[str, str, bytes], Any],
                 make_odom: Callable) -> Tuple[Dict[str, Any], Dict[str, str]]:
    """
    Read ``wanted`` topics of the MCAP ``files``: per topic a column sequence or a list.

    ``deserialize(msgtype, msgdef, raw)`` decodes the other types; ``make_odom`` builds one
    Odom. Raises ColumnsError where this reader does not apply (the caller falls back).
    """
    per: Dict[str, List[Tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
    types: Dict[str, Tuple[str, str]] = {}
    keep: List[Any] = []
    for f in files:
        topics, buffers = scan_mcap(f, wanted)
        keep.append(buffers)
        for name, tp in topics.items():
            if name in types and types[name][0] != tp.msgtype:
                raise ColumnsError(f'{name}: more than one type')
            types[name] = (tp.msgtype, tp.msgdef)
            per.setdefault(name, []).append((np.array(tp.times, dtype=np.int64),
                                             np.array(tp.offsets, dtype=np.int64),
                                             np.array(tp.lengths, dtype=np.int64),
                                             buffers[tp.buffer]))
    out: Dict[str, Any] = {t: [] for t in wanted}
    for name, parts in per.items():
        msgtype, msgdef = types[name]
        times_l, cols_l, items = [], [], []
        for times, offsets, lengths, buf in parts:
            b = np.frombuffer(buf, dtype=np.uint8)
            if msgtype == ODOMETRY:
                cols_l.append(decode_odometry_columns(b, offsets))
            elif msgtype == TWIST:
                cols_l.append(decode_twist_columns(b, offsets))
            else:
                items += [(int(t), deserialize(msgtype, msgdef, bytes(buf[o:o + n])))
                          for t, o, n in zip(times, offsets, lengths)]
            times_l.append(times)
        if msgtype in (ODOMETRY, TWIST):
            times = np.concatenate(times_l)
            order = np.argsort(times, kind='stable')
            cols = {k: (np.concatenate([c[k] for c in cols_l])[order]
                        if isinstance(cols_l[0][k], np.ndarray)
                        else [v for c in cols_l for v in c[k]]) for k in cols_l[0]}
            del b
            if msgtype == ODOMETRY:
                for key in ('frame_id', 'child_frame_id'):  # (lists: sorted as the arrays)
                    cols[key] = [cols[key][i] for i in order]
                out[name] = OdometryColumns(times[order], cols, make_odom)
            else:
                out[name] = TwistColumns(times[order], cols)
        else:
            items.sort(key=lambda m: m[0])
            out[name] = items
    for buffers in keep:  # the columns are copies: the maps can go
        if isinstance(buffers[0], mmap.mmap):
            try:
                buffers[0].close()
            except BufferError:  # pragma: no cover - a view still alive (rosbags messages)
                pass
    return out, {k: v[0] for k, v in types.items()}
