"""Datagram transports by name, for the RDT protocol: `udp` (a real socket; the mock on
127.0.0.1) and `inprocess` (a queue per address inside one process: lockstep simulation,
where the order of every packet must not depend on the kernel's scheduling).

Both offer `sendto(data, address)`, `recv(timeout_s) -> (data, address) | None`
(timeout 0 = do not wait) and `close()`; an endpoint is a context manager.
"""

import collections
import itertools
import socket
import threading

TRANSPORTS = ('udp', 'inprocess')
RECV_BYTES = 256


class UdpEndpoint:
    """A UDP socket, bound to `bind` (host, port) or to an ephemeral 127.0.0.1 port."""

    def __init__(self, bind: tuple | None = None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind or ('127.0.0.1', 0))
        self.address = self.sock.getsockname()
        self._timeout_s = None  # settimeout only when it changes (a syscall each time)

    def sendto(self, data: bytes, address: tuple) -> None:
        self.sock.sendto(data, address)

    def recv(self, timeout_s: float):
        timeout_s = timeout_s if timeout_s > 0 else 0.0
        if timeout_s != self._timeout_s:
            self.sock.settimeout(timeout_s)
            self._timeout_s = timeout_s
        try:
            return self.sock.recvfrom(RECV_BYTES)
        except (BlockingIOError, TimeoutError):
            return None

    def close(self) -> None:
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class InProcessEndpoint:
    """A mailbox in this process's table; sendto an unknown address drops, as UDP does."""

    _table: dict = {}
    _ephemeral = itertools.count(1)
    _table_lock = threading.Lock()

    def __init__(self, bind: tuple | None = None):
        self.address = bind or ('inprocess', next(self._ephemeral))
        self._queue = collections.deque()
        self._ready = threading.Condition()
        with self._table_lock:
            if self.address in self._table:
                raise OSError(f'in-process address {self.address} in use')
            self._table[self.address] = self

    def sendto(self, data: bytes, address: tuple) -> None:
        target = self._table.get(tuple(address))
        if target is not None:
            target._put(bytes(data), self.address)

    def _put(self, data: bytes, source: tuple) -> None:
        with self._ready:
            self._queue.append((data, source))
            self._ready.notify()

    def recv(self, timeout_s: float):
        with self._ready:
            if not self._queue and timeout_s > 0:
                self._ready.wait(timeout_s)
            return self._queue.popleft() if self._queue else None

    def close(self) -> None:
        with self._table_lock:
            if self._table.get(self.address) is self:
                del self._table[self.address]

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_endpoint(transport: str, bind: tuple | None = None):
    """An endpoint of `transport` ('udp' | 'inprocess'); ValueError naming it otherwise."""
    if transport == 'udp':
        return UdpEndpoint(bind)
    if transport == 'inprocess':
        return InProcessEndpoint(bind)
    raise ValueError(f'transport: must be one of {TRANSPORTS}, got {transport!r}')
