"""Emulated ATI Net F/T sensor: RDT over UDP on 127.0.0.1, streaming after a start request.

Real time: a thread streams at rate_hz. Lockstep (`threaded=False`): the caller's `step()`
answers the requests that arrived and sends one record (transport `inprocess` for a
deterministic order).

The wrench comes from a callable (the plant's cuff force, in the sensor frame). Faults:
`stall` (stop sending), `saturate` (status bits set, counts at the int32 limit) and
`garbage` (a short packet and a random 36-byte packet with an old sequence every 100 ms).
"""

import os
import threading
import time
from collections.abc import Callable

from ..devices import rdt
from ..devices.datagram import open_endpoint


class RdtSensorServer:
    """One sensor on 127.0.0.1:port."""

    def __init__(self, name: str, port: int, wrench: Callable[[], tuple], rate_hz: float = 1000.0,
                 counts_per_force: float = 1e6, counts_per_torque: float = 1e6,
                 host: str = '127.0.0.1', transport: str = 'udp', threaded: bool = True):
        self.name = name
        self.wrench = wrench
        self.period_s = 1.0 / rate_hz
        self.cpf, self.cpt = counts_per_force, counts_per_torque
        self.endpoint = open_endpoint(transport, (host, port))
        self.port = self.endpoint.address[1]
        self._next_garbage = 0.0
        self.stall = False
        self.saturate = False
        self.garbage = False
        self.bad_requests = 0
        self.packets_sent = 0
        self._client = None
        self._remaining = 0  # 0 = infinite
        self._bias = [0.0] * 6  # counts subtracted (CMD_SET_BIAS)
        self._next_step_s = -float('inf')
        self._sequence = 0
        self._stop = threading.Event()
        self._thread = None
        if threaded:
            self._thread = threading.Thread(target=self._run, name=f'mock-rdt-{name}',
                                            daemon=True)
            self._thread.start()

    def _handle_request(self, data: bytes, addr) -> None:
        try:
            command, count = rdt.decode_request(data)
        except rdt.MalformedFrameError:
            self.bad_requests += 1
            return
        if command in (rdt.CMD_START_REALTIME, rdt.CMD_START_BUFFERED):
            self._client, self._remaining = addr, count
        elif command == rdt.CMD_STOP:
            self._client = None
        elif command == rdt.CMD_SET_BIAS:  # the sensor's software bias: the reading now is 0
            self._bias = self._raw_counts()

    def _raw_counts(self) -> list[float]:
        fx, fy, fz, tx, ty, tz = self.wrench()
        return [fx * self.cpf, fy * self.cpf, fz * self.cpf,
                tx * self.cpt, ty * self.cpt, tz * self.cpt]

    def _record(self) -> bytes:
        self._sequence += 1
        counts = [c - b for c, b in zip(self._raw_counts(), self._bias, strict=True)]
        status = 0
        if self.saturate:
            status = rdt.STATUS_ERROR | rdt.STATUS_SATURATION
            counts = [rdt.COUNTS_MAX if c >= 0 else -rdt.COUNTS_MAX for c in counts]
        return rdt.encode_record(self._sequence, self._sequence, status, counts)

    def _run(self) -> None:
        next_send = time.monotonic()
        while not self._stop.is_set():
            request = self.endpoint.recv(max(0.0, next_send - time.monotonic()))
            if request is not None:
                self._handle_request(*request)
                continue
            now = time.monotonic()
            next_send = max(next_send + self.period_s, now - self.period_s)
            self._send(now)

    def step(self, now_s: float) -> None:
        """Stepped by the plant: answer the requests that arrived, then send one record if
        one is due (every 1/rate_hz)."""
        while (request := self.endpoint.recv(0.0)) is not None:
            self._handle_request(*request)
        if now_s + 1e-9 >= self._next_step_s:
            due = self._next_step_s + self.period_s
            self._next_step_s = due if due > now_s else now_s + self.period_s  # late: resync
            self._send(now_s)

    def _send(self, now_s: float) -> None:
        if self._client is None or self.stall:
            return
        try:
            self.endpoint.sendto(self._record(), self._client)
            self.packets_sent += 1
            if self.garbage and now_s >= self._next_garbage:
                self._next_garbage = now_s + 0.1
                self.endpoint.sendto(b'\x00\x01\x02', self._client)
                # a well-sized record with a stale sequence number: out of order
                self.endpoint.sendto((1).to_bytes(4, 'big') + os.urandom(32), self._client)
        except OSError:
            self._client = None
        if self._remaining:
            self._remaining -= 1
            if self._remaining == 0:
                self._client = None

    def skip_sequence(self, n: int) -> None:
        """Jump the sequence number by n, as if n records were lost on the way."""
        self._sequence += n

    def close(self) -> None:
        """Stop streaming and close the socket."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        self.endpoint.close()
