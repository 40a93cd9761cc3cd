"""
``recorder``: record topics of any type into a rosbag2 MCAP bag (a new directory per run).

Subscribes with serialized (raw) subscriptions, so messages are stored exactly as received.
Types come from the graph (or ``topic_types``: ``['topic:pkg/msg/Type', ...]``); a topic
whose type changes is recorded with each type in turn (one bag connection per type, a WARN
line); of a topic published with two types at once, which one DDS participant cannot subscribe
to, the one recorded and the ones lost are named in an ERROR line. The QoS of each
subscription matches what the publishers offer, and is stored with the topic. The bag is closed
on shutdown (SIGINT, SIGTERM); every ``flush_period`` s the data so far is flushed to disk, so a
SIGKILL loses at most that much (README: recovering a bag).
"""

import importlib
from typing import Any, Dict, List, Optional, Tuple

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from .common import run_node
from .params import declare_parameters
from ..bag.writer import BagWriter, new_bag_path, QosSpec
from ..core.parameters import RECORDER


def message_class(msgtype: str) -> type:
    """Import the Python class of 'pkg/msg/Name'."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


class RecorderNode(Node):
    """Serialized subscriptions into a BagWriter (see module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        self.p = declare_parameters(self, RECORDER)
        self.topics = [self.resolve_topic_name(t) for t in self.p['topics'] if t]
        self.given: Dict[str, str] = {}
        for entry in self.p['topic_types']:
            if entry:
                topic, _, msgtype = entry.rpartition(':')
                if not topic or msgtype.count('/') != 2:
                    raise ValueError(f"topic_types entry {entry!r} is not 'topic:pkg/msg/Type'")
                self.given[self.resolve_topic_name(topic)] = msgtype
        path = (new_bag_path(self.p['output_dir'], self.p['prefix']) if not self.p['bag_name']
                else new_bag_path(self.p['output_dir'], self.p['bag_name']))
        self.bag = BagWriter(path, self.p['split_size'],
                             int(self.p['split_duration'] * 1e9))
        self.path = path
        self.received: Dict[str, int] = dict.fromkeys(self.topics, 0)
        self.subs: Dict[str, Tuple[str, Any]] = {}  # topic: (type recorded, subscription)
        self.closed = False
        self.write_error: Optional[OSError] = None
        self._discover()
        # (on the node's clock: under a fast sim time a new topic is still found within
        # discovery_period of the run's time)
        self.create_timer(self.p['discovery_period'], self._discover)
        # on the wall clock, as flush_period says: a crash loses at most that much wall time,
        # and sim time 20 times faster does not fsync 20 times as often
        self.create_timer(self.p['flush_period'], self._flush,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'recording {len(self.topics)} topics into {path}')

    def _discover(self) -> None:
        if self.closed:
            return
        graph = dict(self.get_topic_names_and_types())
        for topic in self.topics:
            if topic in self.given:
                if topic not in self.subs:
                    self._subscribe(topic, self.given[topic])
                continue
            if topic in self.subs and graph.get(topic) == [self.subs[topic][0]]:
                continue  # recorded, and no other type in the graph: nothing to look up
            published = sorted({i.topic_type for i in self.get_publishers_info_by_topic(topic)})
            recording = self.subs.get(topic, (None,))[0]
            if recording is None:
                types = published or graph.get(topic) or []
                if types:
                    self._subscribe(topic, types[0])
                    self._warn_types(topic, published, types[0])
            elif published and recording not in published:
                self.get_logger().warning(
                    f'{topic} changed type from {recording} to {published[0]}: recording it as '
                    'a second connection of the topic in the bag')
                self.destroy_subscription(self.subs.pop(topic)[1])
                self._subscribe(topic, published[0])
                self._warn_types(topic, published, published[0])
            else:
                self._warn_types(topic, published, recording)

    def _warn_types(self, topic: str, published: List[str], recording: str) -> None:
        others = [t for t in published if t != recording]
        if others:
            self.get_logger().error(
                f'{topic} is published with {len(published)} types at once: recording '
                f'{recording}; messages of {others} cannot be recorded by one DDS participant '
                '(set topic_types to choose)', throttle_duration_sec=10.0)

    def _offered_qos(self, topic: str) -> List[QosSpec]:
        out = []
        for info in self.get_publishers_info_by_topic(topic):
            q = info.qos_profile
            out.append(QosSpec(reliable=q.reliability == ReliabilityPolicy.RELIABLE,
                               transient_local=q.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                               depth=max(1, int(q.depth))))
        return out

    def _subscribe(self, topic: str, msgtype: str) -> None:
        offered = self._offered_qos(topic)
        reliable = all(q.reliable for q in offered) if offered else True
        latched = bool(offered) and all(q.transient_local for q in offered)
        qos = QoSProfile(depth=self.p['queue_size'],
                         reliability=(ReliabilityPolicy.RELIABLE if reliable
                                      else ReliabilityPolicy.BEST_EFFORT),
                         durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                     else DurabilityPolicy.VOLATILE))
        try:
            cls = message_class(msgtype)
            self.bag.add_topic(topic, msgtype, offered or [QosSpec()])
        except (ImportError, AttributeError, ValueError) as exc:
            self.get_logger().error(f'cannot record {topic} ({msgtype}): {exc}',
                                    throttle_duration_sec=10.0)
            return

        def callback(data: bytes, topic: str = topic, msgtype: str = msgtype) -> None:
            self.received[topic] += 1
            if self.write_error is not None:
                return
            try:
                self.bag.write(topic, self.get_clock().now().nanoseconds, data, msgtype)
            except OSError as exc:
                self._write_failed(exc)

        self.subs[topic] = (msgtype, self.create_subscription(cls, topic, callback, qos,
                                                              raw=True))
        self.get_logger().info(f'recording {topic} [{msgtype}]')

    def _flush(self) -> None:
        if self.write_error is not None or self.closed:
            return
        try:
            self.bag.flush()
        except OSError as exc:
            self._write_failed(exc)

    def _write_failed(self, exc: OSError) -> None:
        """Stop at a full disk (or file-size limit): keep what was written, count the rest lost."""
        self.write_error = exc
        self.get_logger().error(
            f'cannot write {self.path}: {exc.strerror or exc}; recording stops, the bag is '
            'closed with the messages written so far, the rest is counted as lost')
        for _, sub in self.subs.values():
            self.destroy_subscription(sub)
        self.subs.clear()
        self.close()

    def close(self) -> Dict[str, int]:
        """Close the bag; log received and written counts per topic; return written counts."""
        if self.closed:
            return dict(self.bag.counts)
        self.closed = True
        try:
            written = self.bag.close() if self.write_error is None else self.bag.abandon()
        except OSError as exc:
            if self.write_error is None:
                self.write_error = exc
            try:
                written = self.bag.abandon()
            except OSError as again:
                written = dict(self.bag.counts)
                self.get_logger().error(
                    f'{self.path}: not even metadata.yaml can be written ({again}); '
                    'python -m tractor_trailer_ros.bag.recover rebuilds the bag from its MCAP')
        lines = []
        for t in self.topics:
            rx, wr = self.received.get(t, 0), written.get(t, 0)
            why = f' ({rx - wr} lost: {self.write_error})' if rx > wr and self.write_error else ''
            lines.append(f'  {t}: received {rx}, written {wr}{why}')
        if self.write_error is not None:
            lines.append('  (closed after a write error: metadata.yaml lists the complete '
                         'messages; the MCAP has no summary, bag.recover adds one)')
        self.get_logger().info(f'bag closed: {self.path}\n' + '\n'.join(lines))
        return written


def main(args: Optional[list] = None) -> int:
    """Entry point of ``ros2 run tractor_trailer_ros recorder``."""
    return run_node(RecorderNode, args, on_shutdown=lambda n: n.close(), node_name=RECORDER)


if __name__ == '__main__':
    import sys
    sys.exit(main())
