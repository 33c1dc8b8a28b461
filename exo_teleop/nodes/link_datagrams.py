"""The datagrams between teleop_bridge and its link process (nodes/teleop_link.py,
nodes/teleop_link_zenoh.py), on 127.0.0.1: MAGIC (4 bytes) + a tag (1 byte) + the CDR bytes
(or, for STATUS, the Zenoh link's state as JSON). Anything else, or from another address
than the peer's, is dropped and counted. Pure sockets: no rclpy here."""

import socket
import subprocess
import sys

MAGIC = b'EXL1'
HELLO, LEADER_JOINTS, LEADER_POSE, FOLLOWER_WRENCH, STATUS = 0, 1, 2, 3, 4
TOPICS = {LEADER_JOINTS: '/teleop/leader/joint_states', LEADER_POSE: '/teleop/leader/pose',
          FOLLOWER_WRENCH: '/teleop/follower/wrench'}
MAX_DATAGRAM = 65507
HELLO_EVERY_S = 0.5  # the link says hello this often; the bridge notices when it stops
BRIDGE_SILENT_EXIT_S = 5.0  # the link exits when the bridge has been silent this long
LINK_EXECUTOR = 'events'  # the follower's wrench at 500 Hz: with 'single' the process took 19 %
# of a core against 9 % (a 20 s recorded teleoperation session, docs/teleoperation.md)


class LinkError(ValueError):
    """A datagram that is not a link message."""


def encode(tag: int, payload: bytes) -> bytes:
    """One link datagram."""
    if tag not in (HELLO, STATUS, *TOPICS):
        raise LinkError(f'unknown tag {tag}')
    if len(payload) + 5 > MAX_DATAGRAM:
        raise LinkError(f'payload of {len(payload)} bytes does not fit a datagram')
    return MAGIC + bytes([tag]) + payload


def decode(datagram: bytes) -> tuple[int, bytes]:
    """(tag, payload) of a link datagram; LinkError otherwise."""
    if len(datagram) < 5 or datagram[:4] != MAGIC:
        raise LinkError('not a link datagram (magic)')
    tag = datagram[4]
    if tag not in (HELLO, STATUS, *TOPICS):
        raise LinkError(f'unknown tag {tag}')
    return tag, bytes(datagram[5:])


class LinkEnd:
    """One end of the 127.0.0.1 link: a UDP socket, the peer's address once known, counts."""

    def __init__(self, peer_port: int | None = None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.port = self.sock.getsockname()[1]
        self.peer = ('127.0.0.1', peer_port) if peer_port else None
        self.last_heard_s = -float('inf')
        self.counts = {'sent': 0, 'received': 0, 'malformed': 0, 'foreign': 0}
        self.child = None

    def send(self, tag: int, payload: bytes) -> None:
        if self.peer is not None:
            try:
                self.sock.sendto(encode(tag, payload), self.peer)
                self.counts['sent'] += 1
            except OSError:
                self.counts['malformed'] += 1  # the peer is gone: nothing to deliver to

    def accept(self, datagram: bytes, addr, now_s: float):
        """(tag, payload) of a datagram from the peer, or None (dropped and counted). The
        first hello names the peer (the bridge learns the link's port this way)."""
        try:
            tag, payload = decode(datagram)
        except LinkError:
            self.counts['malformed'] += 1
            return None
        if self.peer is None and tag == HELLO:
            self.peer = addr
        if addr != self.peer:
            self.counts['foreign'] += 1
            return None
        self.last_heard_s = now_s
        self.counts['received'] += 1
        return tag, payload

    def drain(self, now_s: float) -> list[tuple[int, bytes]]:
        """Every datagram waiting (non-blocking), accepted ones only; a hello is answered
        (the link exits when its bridge stops answering)."""
        out = []
        while True:
            try:
                datagram, addr = self.sock.recvfrom(MAX_DATAGRAM, socket.MSG_DONTWAIT)
            except (BlockingIOError, InterruptedError):
                return out
            item = self.accept(datagram, addr, now_s)
            if item is not None and item[0] == HELLO:
                self.send(HELLO, b'')
            elif item is not None:
                out.append(item)

    def spawn(self, env: dict, preexec_fn=None, extra_args: tuple = ()) -> None:
        """Start the link process that talks to this end (the bridge's)."""
        self.child = subprocess.Popen(  # noqa: PLW1509 - prctl only, no locks taken
            [sys.executable, '-m', 'exo_teleop.nodes.teleop_link',
             '--bridge-port', str(self.port), *extra_args], env=env, preexec_fn=preexec_fn)

    def close(self) -> None:
        if self.child is not None and self.child.poll() is None:
            self.child.terminate()
            try:
                self.child.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                self.child.kill()
                self.child.wait()
        self.sock.close()
