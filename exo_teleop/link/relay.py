"""A user-space TCP relay that makes a network as it is: a fixed delay, jitter, and seeded
stalls, each direction, for the test hosts (this kernel has no netem).

    python -m exo_teleop.link.relay --listen 10.0.1.1:7448 --upstream 10.0.1.1:7447 \
        --delay-ms 50 --jitter-ms 2 --stall-prob 0.02 --stall-ms 40 --seed 1

Every chunk read from one side is written to the other at (arrival + delay + U(0, jitter),
plus stall_ms with probability stall_prob), never before the chunk ahead of it: TCP keeps
its order, so a stall delays what follows it (head-of-line blocking, as a lost segment's
retransmission does on a real link). Round trip through it = 2 x delay. It prints
`relay: listening on HOST:PORT` when ready and a summary on SIGTERM / Ctrl-C.
"""

import argparse
import collections
import json
import random
import signal
import socket
import sys
import threading
import time

CHUNK = 65536


class Direction:
    """One direction of one connection: a reader thread queues, a writer thread sends at
    each chunk's due time."""

    def __init__(self, src: socket.socket, dst: socket.socket, args, rng: random.Random,
                 stats: dict):
        self.src, self.dst, self.args, self.rng, self.stats = src, dst, args, rng, stats
        self.queue = collections.deque()
        self.ready = threading.Condition()
        self.last_due = 0.0
        self.closed = False

    def _due(self, now: float) -> float:
        a = self.args
        due = now + (a.delay_ms + self.rng.uniform(0.0, a.jitter_ms)) / 1e3
        if a.stall_prob > 0.0 and self.rng.random() < a.stall_prob:
            due += a.stall_ms / 1e3
            self.stats['stalls'] += 1
        self.last_due = max(due, self.last_due)
        return self.last_due

    def read(self) -> None:
        while True:
            try:
                data = self.src.recv(CHUNK)
            except OSError:
                data = b''
            with self.ready:
                if not data:
                    self.closed = True
                    self.ready.notify()
                    return
                self.queue.append((self._due(time.monotonic()), data))
                self.stats['chunks'] += 1
                self.stats['bytes'] += len(data)
                self.ready.notify()

    def write(self) -> None:
        while True:
            with self.ready:
                while not self.queue and not self.closed:
                    self.ready.wait()
                if not self.queue:
                    break
                due, data = self.queue[0]
            wait_s = due - time.monotonic()
            if wait_s > 0.0:
                time.sleep(wait_s)
            with self.ready:
                self.queue.popleft()
            try:
                self.dst.sendall(data)
            except OSError:
                break
        for sock in (self.dst, self.src):
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(':')
    return host, int(port)


def serve(args) -> dict:
    stats = {'connections': 0, 'chunks': 0, 'bytes': 0, 'stalls': 0}
    listener = socket.create_server(_address(args.listen), reuse_port=False)
    sys.stdout.write(f'relay: listening on {args.listen} -> {args.upstream}\n')
    sys.stdout.flush()
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()
        listener.close()
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    while not stop.is_set():
        try:
            client, _ = listener.accept()
        except OSError:
            break
        try:
            upstream = socket.create_connection(_address(args.upstream), timeout=5.0)
        except OSError:
            client.close()
            continue
        upstream.settimeout(None)
        for sock in (client, upstream):
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        stats['connections'] += 1
        n = stats['connections']
        for k, (src, dst) in enumerate(((client, upstream), (upstream, client))):
            direction = Direction(src, dst, args, random.Random(args.seed * 1000 + 2 * n + k),
                                  stats)
            threading.Thread(target=direction.read, daemon=True).start()
            threading.Thread(target=direction.write, daemon=True).start()
    return stats


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='relay', description=__doc__.split('\n\n')[0])
    p.add_argument('--listen', required=True, help='HOST:PORT to accept on')
    p.add_argument('--upstream', required=True, help='HOST:PORT to connect each client to')
    p.add_argument('--delay-ms', type=float, default=0.0, help='one way, each direction')
    p.add_argument('--jitter-ms', type=float, default=0.0)
    p.add_argument('--stall-prob', type=float, default=0.0, help='fraction of chunks stalled')
    p.add_argument('--stall-ms', type=float, default=40.0)
    p.add_argument('--seed', type=int, default=0)
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    stats = serve(args)
    sys.stdout.write(f'relay: {json.dumps(stats)}\n')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
