"""The broadcaster: how the real-time process's topics reach subscribers outside it, without
the loop thread publishing to DDS (what ros2_control's broadcasters do with
realtime_tools::RealtimePublisher, here with a process of its own, as the bag writer has).

Loop side (`Broadcaster`, in the composed process; no rclpy): every composed publisher hands
each message to `offer`, which
- lets it through at up to `outside_rate_hz` per publisher on average, in bursts of up to
  BURST (0 = every message; topics in `full_rate` always), the others counted as `thinned`;
- sends its CDR bytes (bag/cdr.py, serialized once; the recorder's copy when there is one) as
  one datagram of an AF_UNIX SOCK_SEQPACKET pair, non-blocking: when the child is behind and
  the socket's buffer (SEND_BUFFER_BYTES) is full, the message is dropped and counted as
  `dropped`. The loop never waits.
Broadcaster side (`python -m exo_teleop.nodes.broadcast --fd N`, node `broadcaster`): it
publishes what it receives as serialized messages, on the topics, types and QoS of the
composed publishers. It keeps the newest message of each publisher while it catches up (the
older ones are counted as `superseded`), and puts its counts on /diagnostics once a second
(`broadcaster: outside topics`). It exits when the loop's process closes the socket or dies.

Datagrams (little endian): b'T' + JSON {"key", "topic", "type", "qos"} announces publisher
`key` before its first message; b'M' + u16 key + the CDR bytes is one message.
"""

import json
import os
import socket
import struct
import subprocess
import sys
import time

TOPIC, MESSAGE = b'T', b'M'
_KEY = struct.Struct('<H')
SEND_BUFFER_BYTES = 256 * 1024  # about 0.2 s of every topic at full rate
BURST = 10  # messages a publisher may send at once, above outside_rate_hz
MAX_DATAGRAM = 200 * 1024
STATUS_EVERY_S = 1.0
STATUS_NAME = 'broadcaster: outside topics'
DIAGNOSTICS_OF = 'diagnostics_of'  # its value: the nodes whose /diagnostics it publishes
DIAGNOSTICS_KEPT = 16  # newest arrays each /diagnostics publisher keeps for a late subscriber


def diagnostics_qos():
    """The QoS of every /diagnostics publisher: reliable, and transient local with the newest
    DIAGNOSTICS_KEPT arrays (the broadcaster's one writer carries the loop's nodes, each once
    a second): a subscriber that asks for transient local (`ctl status`) has every node's
    state as soon as it has discovered it, not a period later. Volatile subscribers (the
    recorder, `ros2 topic echo`) match it as before."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DIAGNOSTICS_KEPT,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def qos_to_dict(qos) -> dict:
    """The policies a publisher's QoS profile is made of, as ints (rclpy's enum values)."""
    return {'history': int(qos.history), 'depth': int(qos.depth),
            'reliability': int(qos.reliability), 'durability': int(qos.durability)}


def qos_from_dict(values: dict):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy(values['history']), depth=values['depth'],
                      reliability=ReliabilityPolicy(values['reliability']),
                      durability=DurabilityPolicy(values['durability']))


class Broadcaster:
    """The loop's end (see the module docstring). `offer` is called from the publishing
    threads (the loop's and the executor's): each publisher's state is its own."""

    def __init__(self, outside_rate_hz: float, full_rate: tuple = (), env=None, preexec_fn=None):
        if outside_rate_hz < 0.0:
            raise ValueError(f'outside_rate_hz: must be >= 0 (0 = full rate), got '
                             f'{outside_rate_hz}')
        self.rate_hz = outside_rate_hz
        self.full_rate = frozenset(full_rate)
        self.sock, child_end = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)
        self.sock.setblocking(False)
        self.child = subprocess.Popen(  # noqa: PLW1509 - prctl only, no locks taken
            [sys.executable, '-m', 'exo_teleop.nodes.broadcast', '--fd',
             str(child_end.fileno())], pass_fds=(child_end.fileno(),), env=env,
            preexec_fn=preexec_fn, process_group=0)  # Ctrl-C reaches the loop only
        child_end.close()
        self.pid = self.child.pid
        self.keys = {}  # id(IntraPublisher) -> key
        self.tokens, self.refilled = [], []  # per key: the bucket's tokens, when refilled [s]
        self.counts = {'sent': 0, 'thinned': 0, 'dropped': 0}
        self.closed = False

    def announce(self, publisher) -> int | None:
        """Publisher `publisher`'s key, announced to the broadcaster the first time (which
        then makes its DDS publisher); None when the socket has no room for it now."""
        key = self.keys.get(id(publisher))
        if key is not None:
            return key
        from .recorder import type_name
        key = len(self.tokens)
        announce = {'key': key, 'topic': publisher.topic, 'type': type_name(publisher.msg_type),
                    'qos': qos_to_dict(publisher.qos_profile), 'node': publisher.node_name}
        try:
            self.sock.send(TOPIC + json.dumps(announce).encode())  # before its messages
        except OSError:
            return None  # not announced: it is tried again with its next message
        self.tokens.append(float(BURST))
        self.refilled.append(time.monotonic())
        self.keys[id(publisher)] = key
        return key

    def _let_through(self, key: int) -> bool:
        """A token bucket per publisher: outside_rate_hz on average, bursts of up to BURST
        (a node that publishes its diagnostics as several messages at once loses none);
        a stream faster than the rate goes out evenly at the rate. On the monotonic clock,
        not the node's: it meters what real subscribers receive per real second (in
        lockstep, where the node's clock is simulated, there is no broadcaster)."""
        now = time.monotonic()
        tokens = min(BURST, self.tokens[key] + (now - self.refilled[key]) * self.rate_hz)
        self.refilled[key] = now
        if tokens < 1.0:
            self.tokens[key] = tokens
            return False
        self.tokens[key] = tokens - 1.0
        return True

    def offer(self, publisher, msg, data: bytes | None, serialize) -> None:
        """Hand one message on (or thin, or drop it); `data`: its CDR bytes if made already,
        else `serialize(msg)` makes them."""
        if self.closed:
            return
        key = self.announce(publisher)
        if key is None:
            self.counts['dropped'] += 1
            return
        if self.rate_hz and publisher.topic not in self.full_rate and \
                not self._let_through(key):
            self.counts['thinned'] += 1
            return
        if data is None:
            data = serialize(msg)
        if len(data) > MAX_DATAGRAM:
            self.counts['dropped'] += 1
            return
        try:
            self.sock.send(MESSAGE + _KEY.pack(key) + data)
            self.counts['sent'] += 1
        except (BlockingIOError, InterruptedError):
            self.counts['dropped'] += 1
        except OSError:  # the broadcaster is gone: nothing goes out any more
            self.counts['dropped'] += 1
            self.closed = True

    def close(self) -> None:
        """Close the socket (the child then exits) and wait for the child."""
        self.closed = True
        self.sock.close()
        try:
            self.child.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self.child.kill()
            self.child.wait()


# -- the broadcaster process -----------------------------------------------------------------
class Outlet:
    """The child's state: publishers by key, the newest message of each, counts."""

    def __init__(self, node):
        self.node = node
        self.publishers, self.topics = {}, {}  # by key (the loop's publisher)
        self.writers = {}  # (topic, type, QoS) -> the one DDS publisher of that shape
        self.diagnostics_of = set()  # the nodes whose /diagnostics this process publishes
        self.pending = {}  # key -> the newest CDR bytes not yet published
        self.counts = {'published': 0, 'superseded': 0, 'malformed': 0}

    def take(self, datagram: bytes) -> None:
        kind = datagram[:1]
        if kind == TOPIC:
            self._announce(json.loads(datagram[1:]))
        elif kind == MESSAGE and len(datagram) >= 3:
            key = _KEY.unpack_from(datagram, 1)[0]
            if key not in self.publishers:
                self.counts['malformed'] += 1
                return
            self.counts['superseded'] += key in self.pending
            self.pending[key] = datagram[3:]
        else:
            self.counts['malformed'] += 1

    def _announce(self, topic: dict) -> None:
        """One DDS publisher per topic, type and QoS, shared by the loop's publishers of that
        topic (the loop's nodes each publish /diagnostics, say): a subscriber outside has
        one writer per topic to discover, not one per node."""
        from .recorder import message_class
        shape = (topic['topic'], topic['type'], json.dumps(topic['qos'], sort_keys=True))
        publisher = self.writers.get(shape)
        if publisher is None:
            publisher = self.writers[shape] = self.node.create_publisher(
                message_class(topic['type']), topic['topic'], qos_from_dict(topic['qos']))
        self.publishers[topic['key']] = publisher
        self.topics[topic['key']] = topic['topic']
        if topic['topic'] == '/diagnostics':
            self.diagnostics_of.add(topic.get('node', ''))

    def publish_pending(self) -> None:
        for key, data in self.pending.items():
            self.publishers[key].publish(data)
            self.counts['published'] += 1
        self.pending.clear()


def serve(sock: socket.socket, outlet: Outlet, publish_status) -> None:
    """Receive until the loop's end closes: wait for one datagram, take every one waiting
    (newest wins), publish."""
    next_status = time.monotonic() + STATUS_EVERY_S
    while True:
        sock.settimeout(STATUS_EVERY_S)
        try:
            datagram = sock.recv(MAX_DATAGRAM + 16)
        except TimeoutError:
            datagram = None
        except OSError:
            return
        if datagram == b'':
            return
        if datagram is not None:
            outlet.take(datagram)
            sock.setblocking(False)
            while True:
                try:
                    datagram = sock.recv(MAX_DATAGRAM + 16)
                except (BlockingIOError, InterruptedError):
                    break
                if datagram == b'':
                    outlet.publish_pending()
                    return
                outlet.take(datagram)
            outlet.publish_pending()
        if time.monotonic() >= next_status:
            publish_status()
            next_status = time.monotonic() + STATUS_EVERY_S


def main(argv=None) -> int:
    import argparse

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from .common import diag_status, publish_diagnostics
    parser = argparse.ArgumentParser(prog='broadcast', description=__doc__.split('\n\n')[0])
    parser.add_argument('--fd', type=int, required=True)
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    sock = socket.socket(fileno=args.fd)
    os.set_inheritable(args.fd, False)
    rclpy.init(args=['broadcast'])
    node = rclpy.create_node('broadcaster')
    outlet = Outlet(node)
    diag_pub = node.create_publisher(DiagnosticArray, '/diagnostics', diagnostics_qos())

    def publish_status() -> None:
        publish_diagnostics(node, diag_pub, diag_status(
            STATUS_NAME, DiagnosticStatus.OK,
            f'{len(outlet.publishers)} publishers on {len(outlet.writers)} topics',
            {**outlet.counts, DIAGNOSTICS_OF: ','.join(sorted(outlet.diagnostics_of))}))
    try:
        serve(sock, outlet, publish_status)
    except KeyboardInterrupt:
        pass
    finally:
        sys.stdout.write(f'broadcast: {json.dumps(outlet.counts)}\n')
        sys.stdout.flush()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
