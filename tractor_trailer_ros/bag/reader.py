"""Read rosbag2 bags with rosbags; scan the records of cut-off or unclosed MCAP files."""

from dataclasses import dataclass, field
from pathlib import Path
import struct
from typing import Any, Dict, Iterable, Iterator, List, Tuple

from rosbags.rosbag2 import Reader
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

from .columns import ColumnsError, read_columns
from ..cdr import decode_odometry, Odom  # noqa: F401 - Odom: re-exported for callers


class BagError(Exception):
    """A bag that cannot be read, with a message meant for the user."""


@dataclass
class BagContents:
    """Decoded messages per topic as (receive time ns, message), and how they were read."""

    messages: Dict[str, List[Tuple[int, Any]]]
    types: Dict[str, str]
    complete: bool = True
    notes: List[str] = field(default_factory=list)


def _decoder(store: Any, msgtype: str) -> Any:
    if msgtype == 'nav_msgs/msg/Odometry':
        return decode_odometry
    return lambda raw: store.deserialize_cdr(raw, msgtype)


def _mcap_files(path: Path) -> List[Path]:
    if path.is_file() and path.suffix == '.mcap':
        return [path]
    return sorted(path.glob('*.mcap'))


def read_bag(path: str, topics: Iterable[str]) -> BagContents:
    """
    Decode ``topics`` from the bag at ``path`` (a bag directory or an .mcap file).

    A bag closed properly is read with rosbags' Reader. A bag without metadata.yaml, or whose
    MCAP was cut off, is scanned record by record up to the last complete one (``complete`` is
    False and ``notes`` says what happened). Raises BagError for a missing path or no bag.
    """
    p = Path(path)
    wanted = set(topics)
    if not p.exists():
        raise BagError(f'{path}: no such file or directory')
    if p.is_dir() and (p / 'metadata.yaml').is_file():
        try:
            return _read_rosbags(p, wanted)
        except Exception as exc:  # noqa: B902 - any reader failure: try the tolerant scan
            contents = _scan(p, wanted)
            contents.notes.insert(0, f'rosbags could not read the bag ({exc}); scanned it')
            return contents
    if not _mcap_files(p):
        raise BagError(f'{path}: not a rosbag2 bag (no metadata.yaml and no .mcap file)')
    contents = _scan(p, wanted)
    contents.notes.insert(0, 'no metadata.yaml: the bag was not closed; scanned the MCAP')
    return contents


def bag_topics(path: str) -> List[str]:
    """Return the topics a bag holds (from metadata.yaml, else its MCAP records), sorted."""
    p = Path(path)
    meta = p / 'metadata.yaml'
    if p.is_dir() and meta.is_file():
        import yaml
        try:
            info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
            return sorted({t['topic_metadata']['name']
                           for t in info['topics_with_message_count']})
        except (KeyError, TypeError, yaml.YAMLError, UnicodeDecodeError):
            pass  # (a damaged metadata.yaml: read the records)
    topics = set()
    for f in _mcap_files(p):
        topics.update(topic for topic, *_ in mcap_messages(f, {}))
    return sorted(topics)


def _read_rosbags(p: Path, wanted: set) -> BagContents:
    store = get_typestore(Stores.ROS2_JAZZY)
    files = _mcap_files(p)
    if files and not list(p.glob('*.db3')):
        def deserialize(msgtype: str, msgdef: str, raw: bytes) -> Any:
            if msgtype not in store.fielddefs:
                store.register(get_types_from_msg(msgdef, msgtype))
            return store.deserialize_cdr(raw, msgtype)

        try:  # one pass, fixed-layout types in bulk (bag.columns); else rosbags' Reader
            out, types = read_columns(files, wanted, deserialize, Odom)
            return BagContents(out, types)
        except ColumnsError:
            pass
    out: Dict[str, List[Tuple[int, Any]]] = {t: [] for t in wanted}
    types: Dict[str, str] = {}
    with Reader(p) as reader:
        conns = [c for c in reader.connections if c.topic in wanted]
        for c in conns:
            types[c.topic] = c.msgtype
            if c.msgtype not in store.fielddefs:
                store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        decoders = {c.id: _decoder(store, c.msgtype) for c in conns}
        for conn, t_ns, raw in reader.messages(connections=conns):
            out[conn.topic].append((t_ns, decoders[conn.id](raw)))
    return BagContents(out, types)


def mcap_messages(path: Path, status: Dict[str, Any]
                  ) -> Iterator[Tuple[str, str, str, int, bytes]]:
    """
    Yield (topic, msgtype, msgdef, log time ns, CDR data) of each complete message in order.

    Reads record by record (no summary or index needed), so an unclosed or cut-off file yields
    everything before the damage; then ``status['error']`` says what stopped it.
    """
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: Dict[int, Any] = {}
    channels: Dict[int, Any] = {}
    try:
        with open(path, 'rb') as fh:
            for rec in StreamReader(fh, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    ch = channels[rec.channel_id]
                    sc = schemas[ch.schema_id]
                    yield ch.topic, sc.name, sc.data.decode(), rec.log_time, rec.data
    except (McapError, EOFError, ValueError, KeyError, AssertionError, struct.error,
            UnicodeDecodeError) as exc:
        status['error'] = f'{type(exc).__name__}: {exc}'


def _scan(p: Path, wanted: set) -> BagContents:
    store = get_typestore(Stores.ROS2_JAZZY)
    out: Dict[str, List[Tuple[int, Any]]] = {t: [] for t in wanted}
    types: Dict[str, str] = {}
    notes: List[str] = []
    complete = True
    for f in _mcap_files(p):
        status: Dict[str, Any] = {}
        n = 0
        for topic, msgtype, msgdef, t_ns, data in mcap_messages(f, status):
            if topic not in wanted:
                continue
            if msgtype not in store.fielddefs:
                store.register(get_types_from_msg(msgdef, msgtype))
            types[topic] = msgtype
            out[topic].append((t_ns, _decoder(store, msgtype)(data)))
            n += 1
        if 'error' in status:
            complete = False
            notes.append(f"{f.name} is cut off or damaged ({status['error']}); "
                         f'kept the {n} complete messages before it')
    for msgs in out.values():
        msgs.sort(key=lambda m: m[0])
    return BagContents(out, types, complete, notes)
