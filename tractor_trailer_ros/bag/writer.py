"""Write rosbag2 bags (metadata.yaml + MCAP with ros2msg schemas) from serialized messages."""

from dataclasses import dataclass
import datetime
import os
from pathlib import Path
import sys
from typing import Dict, List, Optional, Sequence, Tuple

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

#: Bag format version written (rosbag2 in Jazzy reads and writes 9).
BAG_VERSION = 9


@dataclass(frozen=True)
class QosSpec:
    """Offered QoS of one publisher, as plain values (reliable/durability/history/depth)."""

    reliable: bool = True
    transient_local: bool = False
    keep_all: bool = False
    depth: int = 10

    def to_rosbags(self) -> Qos:
        """Return the rosbags Qos record written into metadata.yaml and the MCAP channel."""
        zero = QosTime(0, 0)
        return Qos(QosHistory.KEEP_ALL if self.keep_all else QosHistory.KEEP_LAST, self.depth,
                   QosReliability.RELIABLE if self.reliable else QosReliability.BEST_EFFORT,
                   QosDurability.TRANSIENT_LOCAL if self.transient_local
                   else QosDurability.VOLATILE, zero, zero, QosLiveliness.AUTOMATIC, zero, False)


def new_bag_path(output_dir: str, prefix: str = 'run') -> Path:
    """Return a bag directory under ``output_dir`` that does not exist yet (time-stamped)."""
    base = Path(output_dir)
    try:
        base.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise ValueError(f'output_dir {output_dir!r} is not a directory') from None
    except PermissionError:
        raise ValueError(f'output_dir {output_dir!r} cannot be created: permission denied') \
            from None
    except OSError as exc:  # (/proc, /sys, a read-only mount, a full disk)
        raise ValueError(f'output_dir {output_dir!r} cannot be created: '
                         f'{exc.strerror or exc}') from None
    if not os.access(base, os.W_OK | os.X_OK):
        raise ValueError(f'output_dir {output_dir!r} is not writable')
    stamp = datetime.datetime.now().strftime('%Y%m%d_%H%M%S')
    for i in range(10000):
        p = base / (f'{prefix}_{stamp}' + (f'_{i}' if i else ''))
        if not p.exists():
            return p
    raise RuntimeError(f'no free bag name under {base}')


def _share_dirs() -> List[Path]:
    dirs = [Path(p) / 'share' for p in os.environ.get('AMENT_PREFIX_PATH', '').split(':') if p]
    dirs.append(Path(sys.prefix) / 'share')
    return dirs


class TypeRegistry:
    """Message definitions for the bag: Jazzy's standard types, else the installed .msg files."""

    def __init__(self) -> None:
        self.typestore = get_typestore(Stores.ROS2_JAZZY)

    def ensure(self, msgtype: str) -> None:
        """Make ``msgtype`` ('pkg/msg/Name') known, loading its .msg file if needed."""
        if msgtype in self.typestore.fielddefs:
            return
        pkg, _, name = msgtype.split('/')
        for share in _share_dirs():
            f = share / pkg / 'msg' / f'{name}.msg'
            if f.is_file():
                self.typestore.register(get_types_from_msg(f.read_text(), msgtype))
                return
        raise ValueError(f'no message definition found for {msgtype}')


class BagWriter:
    """
    A rosbag2 MCAP bag written message by message; optionally split into numbered bags.

    ``split_size`` (bytes) and ``split_duration`` (ns) start a new bag ``<path>_<k>`` when the
    current one exceeds them (0: never). ``flush()`` closes the pending MCAP chunk and hands it
    to the OS, so that a killed process leaves a file readable up to that point.
    """

    def __init__(self, path: Path, split_size: int = 0, split_duration: int = 0,
                 registry: Optional[TypeRegistry] = None) -> None:
        self.base = Path(path)
        if self.base.exists():
            raise FileExistsError(f'{self.base} exists already; not overwriting')
        self.split_size = int(split_size)
        self.split_duration = int(split_duration)
        self.registry = registry or TypeRegistry()
        self.topics: Dict[Tuple[str, str], tuple] = {}
        self.counts: Dict[str, int] = {}
        self.paths: List[Path] = []
        self._writer: Optional[Writer] = None
        self._conns: Dict[Tuple[str, str], object] = {}
        self._first_type: Dict[str, str] = {}
        #: Per type: whether its messages carry bytes past their end (checked on the first).
        self._padded: Dict[str, bool] = {}
        self._bytes = 0
        self._first_ns: Optional[int] = None
        self._open()

    def _open(self) -> None:
        path = self.base if not self.paths else Path(f'{self.base}_{len(self.paths)}')
        self._writer = Writer(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        try:
            self._writer.open()
        except OSError as exc:
            if self.paths:  # (a split under way: the recorder stops with what it wrote)
                raise
            # at start (/proc, /sys, a read-only mount, a full disk): one line, nothing written
            raise ValueError(f'cannot create the bag {path}: {exc.strerror or exc}') from None
        self.paths.append(path)
        self._conns = {}
        self._bytes = 0
        self._first_ns = None
        for (topic, msgtype), qos in self.topics.items():
            self._add(topic, msgtype, qos)

    def _add(self, topic: str, msgtype: str, qos: Sequence[QosSpec]) -> None:
        self._conns[(topic, msgtype)] = self._writer.add_connection(
            topic, msgtype, typestore=self.registry.typestore,
            offered_qos_profiles=[q.to_rosbags() for q in qos])

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[QosSpec] = ()) -> None:
        """
        Register ``topic`` of type ``msgtype`` ('pkg/msg/Name') with its offered QoS.

        A topic published with a second type gets a second connection (MCAP channel) under the
        same name, as in the graph; ``counts`` sums over the types of a topic.
        """
        if (topic, msgtype) in self.topics:
            return
        self.registry.ensure(msgtype)
        self.topics[(topic, msgtype)] = tuple(qos)
        self.counts.setdefault(topic, 0)
        self._first_type.setdefault(topic, msgtype)
        self._add(topic, msgtype, qos)

    def write(self, topic: str, t_ns: int, data: bytes, msgtype: Optional[str] = None) -> None:
        """Write one serialized (CDR) message received at t_ns (``msgtype``: the first one)."""
        if self._first_ns is None:
            self._first_ns = t_ns
        elif ((self.split_size and self._bytes + len(data) > self.split_size)
              or (self.split_duration and t_ns - self._first_ns > self.split_duration)):
            self._writer.close()
            self._open()
            self._first_ns = t_ns
        msgtype = msgtype or self._first_type[topic]
        if self._padded.get(msgtype, True):
            data = self._exact(msgtype, data)
        self._writer.write(self._conns[(topic, msgtype)], t_ns, data)
        self._bytes += len(data)
        self.counts[topic] += 1

    def _exact(self, msgtype: str, data: bytes) -> bytes:
        """
        Return ``data`` without alignment bytes past the message's end.

        Fast CDR aligns an empty float64 sequence at the end of a message (a JointState without
        efforts: 4 bytes), and rosbags' reader refuses more than 3 such bytes ("CDR message
        size mismatch"). The first message of each type is checked; only a type that had them
        is checked again on every message.
        """
        store = self.registry.typestore
        for cut in (0, 4):
            exact = data if not cut else data[:len(data) - cut]
            try:
                store.deserialize_cdr(bytes(exact), msgtype)
            except Exception:  # noqa: B902 - any failure: try the next length
                continue
            self._padded.setdefault(msgtype, cut > 0)
            return exact
        self._padded.setdefault(msgtype, False)  # (not understood: written as it came)
        return data

    def flush(self) -> None:
        """Close the pending chunk and flush it to the OS (survives a SIGKILL from here on)."""
        storage = getattr(self._writer, 'storage', None)
        if storage is None:
            return
        if hasattr(storage, 'close_chunk') and storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
        os.fsync(storage.bio.fileno())

    def abandon(self) -> Dict[str, int]:
        """
        Stop writing after a write error (a full disk); return the counts the file really holds.

        The MCAP summary cannot be written any more, so the file is left as it is (a partial
        last record is ignored by readers that scan) and a metadata.yaml describing its complete
        messages is written beside it: ``ros2 bag info`` and ``analyze`` read the bag, and
        ``bag.recover`` rebuilds a summary. Raises OSError if even metadata.yaml cannot be
        written.
        """
        from .reader import mcap_messages
        storage = getattr(self._writer, 'storage', None)
        self._writer = None
        if storage is not None:
            try:  # the pending chunk, if there is still room for it
                if storage.chunk.bio.tell():
                    storage.close_chunk()
                storage.bio.flush()
            except OSError:
                pass
            try:
                storage.bio.close()
            except OSError:
                pass  # its buffer cannot be flushed either
        path = self.paths[-1]
        mcap = path / f'{path.name}.mcap'
        counts: Dict[Tuple[str, str], int] = dict.fromkeys(self.topics, 0)
        stamps: List[int] = []
        for topic, msgtype, _, t_ns, _ in mcap_messages(mcap, {}):
            counts[(topic, msgtype)] = counts.get((topic, msgtype), 0) + 1
            stamps.append(t_ns)
        self.counts = {topic: 0 for topic, _ in self.topics}
        for (topic, _), n in counts.items():
            self.counts[topic] = self.counts.get(topic, 0) + n
        _write_metadata(path, mcap.name, counts, self.topics, stamps)
        return dict(self.counts)

    def close(self) -> Dict[str, int]:
        """Close the bag (write the MCAP summary and metadata.yaml); return counts per topic."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        return dict(self.counts)


def _write_metadata(path: Path, mcap_name: str, counts: Dict[Tuple[str, str], int],
                    qos: Dict[Tuple[str, str], tuple], stamps: List[int]) -> None:
    """Write ``path/metadata.yaml`` (rosbag2 version 9) for an MCAP file without a summary."""
    import yaml
    start = min(stamps) if stamps else 0
    duration = max(stamps) - start if stamps else 0
    total = sum(counts.values())

    def qos_dicts(specs: tuple) -> list:
        return [{'history': 'keep_all' if q.keep_all else 'keep_last', 'depth': q.depth,
                 'reliability': 'reliable' if q.reliable else 'best_effort',
                 'durability': 'transient_local' if q.transient_local else 'volatile',
                 'deadline': {'sec': 0, 'nsec': 0}, 'lifespan': {'sec': 0, 'nsec': 0},
                 'liveliness': 'automatic', 'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
                 'avoid_ros_namespace_conventions': False} for q in specs]

    info = {
        'version': BAG_VERSION, 'storage_identifier': 'mcap',
        'relative_file_paths': [mcap_name], 'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start}, 'message_count': total,
        'topics_with_message_count': [
            {'topic_metadata': {'name': topic, 'type': msgtype, 'serialization_format': 'cdr',
                                'offered_qos_profiles': qos_dicts(qos.get((topic, msgtype), ())),
                                'type_description_hash': ''},
             'message_count': n} for (topic, msgtype), n in counts.items()],
        'compression_format': '', 'compression_mode': '',
        'files': [{'path': mcap_name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': total}],
        'custom_data': {'closed_by': 'tractor_trailer_ros after a write error: no MCAP summary'},
        'ros_distro': 'jazzy',
    }
    tmp = path / 'metadata.yaml.tmp'
    tmp.write_text(yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False))
    tmp.replace(path / 'metadata.yaml')
