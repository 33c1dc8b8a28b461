"""`recorder`: every /exo, /teleop, /mock and /diagnostics topic (or a list) to an MCAP bag.

Subscriptions are raw (the CDR bytes are written as received, never deserialized), created as
publishers appear (discovery every discovery_period_s), with QoS matching the publishers
(best effort if any offers only that). Log time = receive time, publish time = header stamp
when the type starts with a std_msgs/Header (both on the node's clock: simulated time in
lockstep). `~/stop` (or Ctrl-C / SIGTERM) closes the bag. Callbacks only queue the bytes; a
writer thread sends them every 10 ms to the bag writer process (bag/process.py: MCAP records,
indexes and compression on an interpreter of its own), so that composed in the real-time
loop (where its callbacks run in the loop thread) recording costs the loop one serialization
per message and the process's GIL a frame header per message. A recorder killed outright
still leaves a finished bag: the writer process reads to the end of the pipe and closes it.

The writer process runs at normal scheduling: on a busy desktop it takes its turns with the
person's tools. What it cannot take yet waits in the recorder's queue, up to
`max_queue_bytes`; beyond that a message is dropped and counted as lost (an error in the log
says so once, and when the queue has drained), so that a stalled disk or writer costs the
bag messages, never the real-time process its memory.
"""

import collections
import importlib
import struct
import threading
import time

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from ..bag.msgdefs import DefinitionNotFoundError, has_header
from ..bag.process import BagError, BagProcess
from ..bag.writer import qos_dict
from .common import ParameterError, declare, run_node
from .intra import TopicNode, active_hub

DEFAULT_PREFIXES = ('/exo', '/teleop', '/mock', '/diagnostics')
QUEUE_DEPTH = 1000
# composed (one process with the loop): topics that other processes publish too, taken from DDS
# so that theirs are recorded as well (nodes/intra.py `from_dds`); the loop's own topics come
# by hand-off, and nothing outside can inject into them
FROM_DDS_TOPICS = ('/diagnostics',)
WRITER_TIMEOUT_S = 30.0  # close(): the writer thread's last send, at most (then killed)


def message_class(type_name: str):
    """The Python class of `pkg/msg/Type`."""
    package, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def type_name(msg_type) -> str:
    """'sensor_msgs/msg/JointState' of a message class (message_class's inverse)."""
    return f'{msg_type.__module__.split(".")[0]}/msg/{msg_type.__name__}'


def header_stamp_ns(data: bytes) -> int:
    """Stamp of a CDR message whose first field is a std_msgs/Header (0 if unreadable)."""
    if len(data) < 12:
        return 0
    sec, nanosec = struct.unpack_from('<iI' if data[1] & 1 else '>iI', data, 4)
    return max(0, sec * 1_000_000_000 + nanosec)


def _policy_name(policy) -> str:
    return policy.name.lower() if hasattr(policy, 'name') else str(policy)


class Recorder(TopicNode):
    """The recorder node (see module docstring)."""

    NAME = 'recorder'
    EXECUTOR = 'single'  # device threads: the stock executor (docs/node-graph.md, "Executors")

    def __init__(self, **kwargs):
        super().__init__(self.NAME, **kwargs)
        output = declare(self, 'output', f'session_{time.strftime("%Y%m%d_%H%M%S")}',
                         'bag directory (must not exist or be empty)', read_only=True)
        self.topic_filter = declare(self, 'topics', [''],
                                    'topics to record; empty = every /exo /teleop /mock '
                                    '/diagnostics topic', read_only=True)
        self.topic_filter = [t for t in self.topic_filter if t]
        compression = declare(self, 'compression', 'zstd', 'none | zstd | lz4', read_only=True)
        chunk = declare(self, 'chunk_size_bytes', 256 * 1024, 'MCAP chunk size', read_only=True,
                        min_value=1024)
        max_size = declare(self, 'max_bag_size_bytes', 0, 'split above this size (0 = never)',
                           read_only=True, min_value=0)
        max_duration = declare(self, 'max_bag_duration_s', 0.0,
                               'split after this long (0 = never)', read_only=True,
                               min_value=0.0)
        period = declare(self, 'discovery_period_s', 0.5, 'how often to look for new topics',
                         read_only=True, min_value=0.01)
        self.max_queue_bytes = declare(
            self, 'max_queue_bytes', 256 * 1024 * 1024, 'messages waiting for the bag writer '
            'process, at most (beyond: dropped, counted as lost)', read_only=True,
            min_value=1024 * 1024)
        try:
            self.bag = BagProcess(output, compression, chunk, max_size, max_duration)
        except ValueError as err:
            raise ParameterError(str(err)) from err
        self.lost = 0  # messages received that the writer process could not take
        self.received = {}
        self.skipped = {}  # topic -> reason
        self._queue = collections.deque()  # (topic, bytes, log ns, has a header)
        self._queue_lock = threading.Lock()  # the queued bytes' count: callbacks and writer
        self.queued_bytes = 0  # in the queue now
        self.dropped = 0  # messages lost to a full queue (counted in lost too)
        self._dropping, self._dropped_before = False, 0  # the writer thread's log of it
        self._bag_lock = threading.Lock()
        self._writer_stop = threading.Event()
        self._writer = threading.Thread(target=self._write_queued, name='recorder-writer',
                                        daemon=True)
        self._writer.start()
        self._raw_subscriptions = {}
        self.create_service(Trigger, '~/stop', self._on_stop)
        self.discovery_timer = self.create_timer(period, self.discover)
        self.discover()
        # last: a SIGTERM before this line stops a node that does not exist yet (run_node
        # then has nothing to close; the writer process still finishes the bag at the pipe's
        # end), one after it a node that close() finishes (test_writer waits for the line)
        self.get_logger().info(f'recording to {self.bag.directory} ({compression})')

    def _wanted(self, topic: str) -> bool:
        if self.topic_filter:
            return topic in self.topic_filter
        return any(topic == p or topic.startswith(p + '/') for p in DEFAULT_PREFIXES)

    def discover(self) -> None:
        """Subscribe to wanted topics that have appeared since the last call: the composed
        nodes' topics from the process's hub (they have no DDS writer here when a
        broadcaster carries them outside), every other from the DDS graph."""
        if self.bag is None:
            return
        hub = active_hub()
        composed = hub.composed_topics() if hub is not None else {}
        for topic, publishers in composed.items():
            if self._new(topic):
                self._subscribe(topic, type_name(publishers[0].msg_type), publishers)
        for topic, types in self.get_topic_names_and_types():
            if not self._new(topic) or topic in composed:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            self._subscribe(topic, types[0], publishers)

    def _new(self, topic: str) -> bool:
        known = topic in self._raw_subscriptions or topic in self.skipped
        return not known and self._wanted(topic)

    def _subscribe(self, topic: str, type_name: str, publishers) -> None:
        offered = [qos_dict(history=_policy_name(p.qos_profile.history),
                            depth=int(p.qos_profile.depth),
                            reliability=_policy_name(p.qos_profile.reliability),
                            durability=_policy_name(p.qos_profile.durability))
                   for p in publishers]
        try:
            msg_type = message_class(type_name)
            with self._bag_lock:
                self.bag.add_topic(topic, type_name, offered)
            stamped = has_header(type_name)
        except (DefinitionNotFoundError, ImportError, AttributeError, ValueError) as err:
            self.skipped[topic] = str(err)
            self.get_logger().warn(f'not recording {topic} ({type_name}): {err}')
            return
        best_effort = any(p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                          for p in publishers)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=QUEUE_DEPTH,
                         reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
                         else ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        self.received[topic] = 0
        self._raw_subscriptions[topic] = self.create_subscription(
            msg_type, topic, self._writer_for(topic, stamped), qos, raw=True,
            from_dds=topic in FROM_DDS_TOPICS)
        self.get_logger().info(f'recording {topic} [{type_name}]')

    def _writer_for(self, topic: str, stamped: bool):
        def on_message(data: bytes) -> None:
            self.received[topic] += 1
            if self.bag is None:
                self.lost += 1
                return
            with self._queue_lock:
                if self.queued_bytes + len(data) > self.max_queue_bytes:
                    self.dropped += 1
                    self.lost += 1
                    return
                self.queued_bytes += len(data)
            self._queue.append((topic, data, self.now_ns(), stamped))
        return on_message

    def _write_queued(self) -> None:
        """Writer thread: everything queued goes to the bag, until close()."""
        while not self._writer_stop.wait(0.01):
            self._flush()
        self._flush()

    def _flush(self) -> None:
        with self._bag_lock:
            if self.bag is None:
                return
            queue, write = self._queue, self.bag.write
            taken_bytes = 0
            for _ in range(len(queue)):
                topic, data, log_ns, stamped = queue.popleft()
                write(topic, data, log_ns, header_stamp_ns(data) if stamped else log_ns)
                taken_bytes += len(data)
            try:
                self.bag.flush()  # blocks while the writer process is behind
            except BagError as err:
                self._writer_failed(err)
            with self._queue_lock:
                self.queued_bytes -= taken_bytes
            self._say_dropped()

    def _say_dropped(self) -> None:
        """Writer thread: an error when messages start being dropped, and when the queue is
        back under half its bound."""
        if not self._dropping and self.dropped > self._dropped_before:
            self._dropping = True
            self.get_logger().error(
                f'the bag writer process is {self.max_queue_bytes / 2 ** 20:g} MiB behind '
                '(max_queue_bytes): new messages are dropped, counted as lost')
        elif self._dropping and self.queued_bytes < self.max_queue_bytes // 2:
            self._dropping = False
            self.get_logger().error(f'the bag writer process caught up: '
                                    f'{self.dropped - self._dropped_before} messages dropped')
            self._dropped_before = self.dropped

    def _writer_failed(self, err: BagError) -> None:
        """The writer process is gone: say so once, count what is lost, record no more."""
        self.get_logger().error(f'recording stopped: {err}; every later message is lost '
                                '(counted)')
        self.lost += sum(self.received.values()) - self.bag.delivered
        self._queue.clear()
        self.bag = None

    def _kill_stuck_writer(self) -> None:
        """The writer thread is still sending to a writer process that takes nothing (stopped,
        or on a stalled disk): kill that process, so that close() returns (the writer thread
        sees the pipe close and counts the rest as lost); the bag is left unfinished."""
        bag = self.bag
        if bag is not None:
            self.get_logger().error(f'bag writer process {bag.pid} took nothing for '
                                    f'{WRITER_TIMEOUT_S:g} s: killed, {bag.directory} is left '
                                    'unfinished')
            bag.kill()
        self._writer.join(timeout=5.0)

    def _on_stop(self, request, response):
        self.close()
        response.success = not self.lost
        response.message = (f'bag closed: {sum(self.received.values())} messages received, '
                            f'{self.lost} lost')
        return response

    def close(self) -> None:
        """Close the bag (idempotent)."""
        self._writer_stop.set()
        if self._writer is not threading.current_thread():
            self._writer.join(timeout=WRITER_TIMEOUT_S)
            if self._writer.is_alive():
                self._kill_stuck_writer()
        self._flush()
        with self._bag_lock:
            bag, self.bag = self.bag, None
            if bag is None:
                return
            try:
                summary = bag.close()
            except BagError as err:
                self.get_logger().error(f'{bag.directory}: {err}')
                return
        self.get_logger().info(f'closed {bag.directory}: {summary["messages"]} messages '
                               f'written of {sum(self.received.values())} received')
        if summary['truncated']:
            self.get_logger().error(f'{bag.directory}: the last message sent was cut off')


def main(args=None):
    """ros2 run exo_teleop recorder."""
    return run_node(Recorder, args)


if __name__ == '__main__':
    raise SystemExit(main())
