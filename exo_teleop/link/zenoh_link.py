"""One end of the teleoperation link over Zenoh (no rclpy: the process around it moves the
CDR bytes to and from ROS).

The leader end sends /teleop/leader/joint_states and /teleop/leader/pose and receives
/teleop/follower/wrench; the follower end the reverse. Keys: link/zconfig.ros_name_to_key.
Every sample carries its proof (link/signing.py: signed, then MAC'd under a key the two
certified ends agree) and every received one is checked, unless
`require_signature` is off (a robot behind the standard zenoh-bridge-ros2dds cannot sign:
then the router's access-control list is the only guard).

Beside the data each end puts, under its own prefix (`teleop/<side>/link/...`, within what
the router's ACL lets its role publish):
- `identity`: its certificate (DER) and ephemeral X25519 key, signed, every
  IDENTITY_EVERY_S and at once when a new peer shows up, so the peer can check it;
- the leader `ping` (its monotonic clock, every PING_EVERY_S), the follower `pong` (the same
  bytes back): the link's round trip, measured in-band.

The session is opened in a thread of its own and opened again until it succeeds (a client
cannot open without a router); once open, Zenoh reconnects to the router by itself.
"""

import struct
import threading
import time
from collections import deque

import numpy as np

from ..core.stats import percentiles
from ..realtime import ZenohThreadPromoter
from . import signing
from .zconfig import LinkSettings, other_side, ros_name_to_key

TOPICS = {'leader': ('/teleop/leader/joint_states', '/teleop/leader/pose'),
          'follower': ('/teleop/follower/wrench',)}
PING_EVERY_S = 0.2
PEER_SILENT_S = 2.0  # no identity or echo from the peer this long: the peer is reported gone
OPEN_RETRY_S = 0.5
RTT_WINDOW = 100  # round trips kept for the percentiles
PING = struct.Struct('<Qq')  # seq, sender's monotonic ns
RECEIVE_RING = 256  # samples of a topic a polled end holds between polls (1 s of poses)
PROMOTE_EVERY_S = 1.0  # Zenoh's threads set one above the owner's SCHED_FIFO (realtime.py)


def _now_ns() -> int:
    return time.time_ns()


class ZenohLink:
    """One end of the link. With `on_data`, `on_data(ros_name, cdr_bytes)` is called for
    every accepted sample, from Zenoh's thread. Without it the end is polled: samples wait
    in a ring of RECEIVE_RING per topic (the oldest dropped when it is full; `ring_full`
    counts the polls that found one full) until the owner's loop calls `poll()`, which
    checks them and returns the accepted data. An owner whose loop holds the GIL most of
    the time polls: a callback would wait for the GIL on Zenoh's receiving thread, and every
    sample behind it with it (remote_sim's 1 kHz cycle: poses took 1.8 ms p50 to reach it,
    against 1.0 ms polled, docs/teleoperation.md). `receive` names the peer's topics this end
    takes (default all): nothing else of the peer's crosses to it, nor costs a check.
    In a SCHED_FIFO process, the end's thread sets Zenoh's threads one priority above the
    process's (realtime.promote_zenoh_threads), so that a sample does not wait for the
    owner's thread to block at each of Zenoh's hops."""

    def __init__(self, settings: LinkSettings, side: str, peer_name: str,
                 require_signature: bool, on_data=None, max_age_s: float = signing.MAX_AGE_S,
                 log=print, receive: tuple | None = None):
        self.settings, self.side, self.peer_side = settings, side, other_side(side)
        self.peer_name = peer_name
        self.require_signature = require_signature
        self.on_data = on_data
        self.log = log
        self.channel = None  # None: no certificate (insecure, unsigned: tests only)
        if settings.key is not None and settings.ca is not None:
            self.channel = signing.Channel(settings.key, settings.identity.fingerprint,
                                           settings.ca, peer_name, max_age_s,
                                           certificate_der=self._certificate_der())
        own = f'teleop/{side}/link'
        peer = f'teleop/{self.peer_side}/link'
        self.keys_out = {name: ros_name_to_key(name) for name in TOPICS[side]}
        unknown = set(receive or ()) - set(TOPICS[self.peer_side])
        if unknown:
            raise ValueError(f'receive: not a topic of the {self.peer_side}: {sorted(unknown)}')
        self.keys_in = {ros_name_to_key(name): name
                        for name in (receive or TOPICS[self.peer_side])}
        self.key_identity, self.key_peer_identity = f'{own}/identity', f'{peer}/identity'
        self.key_ping = 'teleop/leader/link/ping'
        self.key_pong = 'teleop/follower/link/pong'
        self.session = None
        self.subscribers = []
        self.publishers = {}
        self.open_error = ''
        self.counts = {'sent': 0, 'received': 0, 'accepted_unsigned': 0, 'send_errors': 0}
        if on_data is None:
            self.counts['ring_full'] = 0
        self.rtt_ms = deque(maxlen=RTT_WINDOW)
        self.peer_heard_mono = -float('inf')
        self._ping_seq = 0
        self._last_identity_error = ''
        self._promote = ZenohThreadPromoter()  # Zenoh's threads, above this end's owner
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name='zenoh-link', daemon=True)

    # -- life ----------------------------------------------------------------------------
    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=3.0)
        with self._lock:
            session, self.session = self.session, None
        if session is not None:
            session.close()

    def _open(self) -> bool:
        import zenoh
        try:
            session = zenoh.open(self.settings.config)
        except Exception as err:  # noqa: BLE001 - ZError: no router reachable, TLS refused
            error = str(err).strip().splitlines()[0] if str(err).strip() else repr(err)
            if error != self.open_error:
                self.log(f'zenoh link: cannot open the session ({error}); retrying')
            self.open_error = error
            return False
        express = {'congestion_control': zenoh.CongestionControl.DROP, 'express': True}
        self.publishers = {key: session.declare_publisher(key, **express)
                           for key in (*self.keys_out.values(), self.key_identity,
                                       self.key_ping if self.side == 'leader' else
                                       self.key_pong)}
        # the peer's link keys and the topics this end receives (no others cross to it);
        # kept: zenoh undeclares a subscriber whose object is dropped
        self.subscribers = [session.declare_subscriber(key, self._handler())
                            for key in (f'teleop/{self.peer_side}/link/**', *self.keys_in)]
        with self._lock:
            self.session = session
        self.open_error = ''
        self.log(f'zenoh link: session open ({self.settings.mode}, '
                 f'{", ".join(self.settings.endpoints)})')
        return True

    def _run(self) -> None:
        """Open (retrying), then announce the identity and ping until closed."""
        while not self._stop.is_set() and not self._open():
            self._stop.wait(OPEN_RETRY_S)
        next_identity = next_ping = next_promote = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_promote:  # Zenoh starts some of its threads once a link is up
                self._promote(now)
                next_promote = now + PROMOTE_EVERY_S
            if now >= next_identity and self.channel is not None:
                self._put_identity()
                next_identity = now + signing.IDENTITY_EVERY_S
            if now >= next_ping and self.side == 'leader':
                self._ping_seq += 1
                self._put(self.key_ping, PING.pack(self._ping_seq, time.monotonic_ns()))
                next_ping = now + PING_EVERY_S
            self._stop.wait(min(PING_EVERY_S, signing.IDENTITY_EVERY_S) / 2)

    def _certificate_der(self) -> bytes:
        from cryptography.hazmat.primitives import serialization

        from .certs import load_certificate
        paths = self.settings.cert_paths  # an end has one identity (zconfig.load_link)
        path = paths.get('connect_certificate') or paths['listen_certificate']
        return load_certificate(path).public_bytes(serialization.Encoding.DER)

    def _put_identity(self) -> None:
        self._put(self.key_identity, self.channel.identity_payload(), sign=True)

    # -- sending -------------------------------------------------------------------------
    def send(self, ros_name: str, payload: bytes) -> bool:
        """Put one sample of a topic of this side; False when the session is not open."""
        key = self.keys_out[ros_name]
        ok = self._put(key, payload)
        if ok:
            self.counts['sent'] += 1
        return ok

    def _put(self, key: str, payload: bytes, sign: bool = False) -> bool:
        publisher = self.publishers.get(key)
        if publisher is None or self.session is None:
            return False
        with self._send_lock:  # one sequence for every key: numbered in the order put
            attachment = None
            if self.channel is not None:
                attachment = self.channel.attachment(key, payload, _now_ns(), sign)
            try:
                publisher.put(payload, attachment=attachment)
            except Exception:  # noqa: BLE001 - closing, or the router refused
                self.counts['send_errors'] += 1
                return False
        return True

    # -- receiving -----------------------------------------------------------------------
    def _handler(self):
        import zenoh
        if self.on_data is None:
            return zenoh.handlers.RingChannel(RECEIVE_RING)
        return lambda sample: self._on_sample(sample, self.on_data)

    def poll(self) -> list[tuple[str, bytes]]:
        """A polled end: check every sample waiting; the accepted data, each topic's
        oldest first, as [(ros_name, cdr_bytes)]. Identity, ping and pong are handled here
        too."""
        out = []
        for subscriber in self.subscribers if self.session is not None else ():
            taken = 0
            while (sample := subscriber.try_recv()) is not None:
                taken += 1
                self._on_sample(sample, lambda name, payload: out.append((name, payload)))
            if taken >= RECEIVE_RING:
                self.counts['ring_full'] += 1  # the oldest may have been dropped meanwhile
        return out

    def _on_sample(self, sample, deliver) -> None:
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        attachment = sample.attachment.to_bytes() if sample.attachment is not None else None
        now_ns = _now_ns()
        if key == self.key_peer_identity:
            self._on_identity(key, payload, attachment, now_ns)
        elif key in self.keys_in:
            if self._accept(key, payload, attachment, now_ns):
                self.counts['received'] += 1
                deliver(self.keys_in[key], payload)
        elif key == self.key_ping and self.side == 'follower':
            if self._accept(key, payload, attachment, now_ns):
                self.peer_heard_mono = time.monotonic()
                self._put(self.key_pong, payload)
        elif key == self.key_pong and self.side == 'leader':
            if self._accept(key, payload, attachment, now_ns) and len(payload) == PING.size:
                self.peer_heard_mono = time.monotonic()
                _, sent_ns = PING.unpack(payload)
                self.rtt_ms.append((time.monotonic_ns() - sent_ns) / 1e6)

    def _accept(self, key, payload, attachment, now_ns) -> bool:
        if not self.require_signature:
            self.counts['accepted_unsigned'] += attachment is None
            return True
        if self.channel is None:
            return False
        return self.channel.check(key, payload, attachment, now_ns) is None

    def _on_identity(self, key, payload, attachment, now_ns) -> None:
        if self.channel is None:
            return
        known = self.channel.newest
        error = self.channel.offer_identity(key, payload, attachment, now_ns)
        if error is None:
            self.peer_heard_mono = time.monotonic()
            if self.channel.newest is not known:
                self._put_identity()  # a new peer (or boot of it): it learns this end at once
        elif error != self._last_identity_error:
            self.log(f'zenoh link: peer identity refused: {error}')
        self._last_identity_error = error or ''

    # -- state ---------------------------------------------------------------------------
    def connected(self) -> bool:
        session = self.session
        if session is None:
            return False
        try:
            return bool(list(session.info.routers_zid()) or list(session.info.peers_zid()))
        except Exception:  # noqa: BLE001 - closed meanwhile
            return False

    def status(self) -> dict:
        """The link's state for /diagnostics: state, reason, peer, round trip, refusals,
        certificate days left."""
        connected = self.connected()
        peer_fresh = time.monotonic() - self.peer_heard_mono <= PEER_SILENT_S
        if self.session is None:
            state, reason = 'down', self.open_error or 'opening the session'
        elif not connected:
            state, reason = 'down', 'no router or peer connected'
        elif not peer_fresh and self.require_signature:
            state, reason = 'down', f'no checked {self.peer_name!r} heard for {PEER_SILENT_S:g} s'
        else:
            state, reason = 'up', ''
        out = {'state': state, 'reason': reason, 'insecure': self.settings.insecure,
               'require_signature': self.require_signature, 'connected': connected,
               **self.counts}
        peer = self.channel.peer if self.channel is not None else None
        out['peer'] = peer.common_name if peer is not None and peer_fresh else ''
        if peer is not None:
            out['peer_cert_days_left'] = round(peer.days_left(), 1)
        if self.settings.identity is not None:
            out['cert_days_left'] = round(self.settings.identity.days_left(), 1)
        if self.channel is not None:
            out.update({f'refused_{k}': v for k, v in self.channel.counts.items()})
        if self.rtt_ms:  # the newest only while the peer answers; the window's percentiles
            rtt = np.array(self.rtt_ms)
            if peer_fresh:
                out['rtt_ms'] = round(float(rtt[-1]), 3)
            stats = percentiles(rtt)
            out.update(rtt_ms_p50=round(stats['p50'], 3), rtt_ms_p99=round(stats['p99'], 3))
        return out
