"""Emulated ATI Net F/T sensor: RDT over UDP on 127.0.0.1, streaming after a start request.

The wrench comes from a callable (the plant's cuff force, in the sensor frame). Faults:
`stall` (stop sending), `saturate` (status bits set, counts at the int32 limit) and
`garbage` (a short packet and a random 36-byte packet with an old sequence every 100 ms).
"""

import os
import select
import socket
import threading
import time
from collections.abc import Callable

from ..devices import rdt


class RdtSensorServer:
    """One sensor on 127.0.0.1:port."""

    def __init__(self, name: str, port: int, wrench: Callable[[], tuple], rate_hz: float = 1000.0,
                 counts_per_force: float = 1e6, counts_per_torque: float = 1e6,
                 host: str = '127.0.0.1'):
        self.name = name
        self.wrench = wrench
        self.period_s = 1.0 / rate_hz
        self.cpf, self.cpt = counts_per_force, counts_per_torque
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.port = self.sock.getsockname()[1]
        self.stall = False
        self.saturate = False
        self.garbage = False
        self.bad_requests = 0
        self.packets_sent = 0
        self._client = None
        self._remaining = 0  # 0 = infinite
        self._sequence = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f'mock-rdt-{name}', daemon=True)
        self._thread.start()

    def _handle_request(self) -> None:
        data, addr = self.sock.recvfrom(64)
        try:
            command, count = rdt.decode_request(data)
        except rdt.MalformedFrameError:
            self.bad_requests += 1
            return
        if command in (rdt.CMD_START_REALTIME, rdt.CMD_START_BUFFERED):
            self._client, self._remaining = addr, count
        elif command == rdt.CMD_STOP:
            self._client = None

    def _record(self) -> bytes:
        self._sequence += 1
        fx, fy, fz, tx, ty, tz = self.wrench()
        counts = [fx * self.cpf, fy * self.cpf, fz * self.cpf,
                  tx * self.cpt, ty * self.cpt, tz * self.cpt]
        status = 0
        if self.saturate:
            status = rdt.STATUS_ERROR | rdt.STATUS_SATURATION
            counts = [rdt.COUNTS_MAX if c >= 0 else -rdt.COUNTS_MAX for c in counts]
        return rdt.encode_record(self._sequence, self._sequence, status, counts)

    def _run(self) -> None:
        next_send = time.monotonic()
        next_garbage = next_send
        while not self._stop.is_set():
            timeout = max(0.0, next_send - time.monotonic())
            readable, _, _ = select.select([self.sock], [], [], timeout)
            if readable:
                self._handle_request()
                continue
            now = time.monotonic()
            next_send = max(next_send + self.period_s, now - self.period_s)
            if self._client is None or self.stall:
                continue
            try:
                self.sock.sendto(self._record(), self._client)
                self.packets_sent += 1
                if self.garbage and now >= next_garbage:
                    next_garbage = now + 0.1
                    self.sock.sendto(b'\x00\x01\x02', self._client)
                    # a well-sized record with a stale sequence number: out of order
                    self.sock.sendto((1).to_bytes(4, 'big') + os.urandom(32), self._client)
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
        self._thread.join(timeout=1.0)
        self.sock.close()
