"""Put an emulated MotorBank on the wire: a python-can `virtual` channel (same process) or a
socketcand-protocol TCP server on 127.0.0.1 (separate processes, python-can's `socketcand`).

socketcand rawmode, as python-can speaks it: server `< hi >`; client `< open CH >` -> `< ok >`,
`< rawmode >` -> `< ok >`; client frames `< send ID DLC b0 b1 ... >` (hex); server frames
`< frame ID SECS.USECS DATAHEX >`.
"""

import queue
import socket
import threading
import time

import can

from ..devices.can_bus import VirtualBus
from ..realtime import try_promote_thread
from .mit_firmware import MotorBank
from .timing import GapMeter

SEND_QUEUE_FRAMES = 4096  # per client; beyond this a client that does not read loses frames


class VirtualCanServer:
    """Answers frames on a python-can virtual channel: from a background thread, or (lockstep,
    `threaded=False`) whenever the caller calls `poll()`."""

    def __init__(self, bank: MotorBank, channel: str, threaded: bool = True,
                 thread_priority: int = 0):
        self.bank = bank
        self.thread_priority = thread_priority
        self.scheduling_errors = []
        self.reply_gaps = GapMeter()  # real time between two answers to the bus
        self.bus = VirtualBus(channel=channel, receive_own_messages=False)
        self._stop = threading.Event()
        self._thread = None
        if threaded:
            self._thread = threading.Thread(target=self._run, name='mock-can-virtual',
                                            daemon=True)
            self._thread.start()

    def _run(self) -> None:
        try_promote_thread(self.thread_priority, self.scheduling_errors)
        while not self._stop.is_set():
            msg = self.bus.recv(0.05)
            if msg is not None:
                self._answer(msg)

    def poll(self) -> int:
        """Answer every frame queued now (lockstep); returns how many were read."""
        n = 0
        while (msg := self.bus.recv(0.0)) is not None:
            self._answer(msg)
            n += 1
        return n

    def _answer(self, msg) -> None:
        replies = self.bank.handle_frame(msg.arbitration_id, bytes(msg.data))
        if replies and self._thread is not None:  # real time only (lockstep: no wall clock)
            self.reply_gaps.note()
        for arb_id, data in replies:
            self.send(arb_id, data)

    def send(self, arbitration_id: int, data: bytes) -> None:
        """Put any frame on the bus (also used to inject garbage)."""
        self.bus.send(can.Message(arbitration_id=arbitration_id, data=data,
                                  is_extended_id=False))

    def close(self) -> None:
        """Stop the thread and release the channel."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        self.bus.shutdown()


def format_frame(arbitration_id: int, data: bytes, stamp_s: float) -> bytes:
    """`< frame ID SECS.USECS DATAHEX >` as socketcand sends it."""
    return f'< frame {arbitration_id:03X} {stamp_s:.6f} {data.hex().upper()} >'.encode('ascii')


def parse_send(command: str) -> tuple[int, bytes] | None:
    """(id, data) of `send ID DLC b0 ...` (inner text of one `< ... >`); None if malformed."""
    parts = command.split()
    if len(parts) < 3 or parts[0] != 'send':
        return None
    try:
        arbitration_id, dlc = int(parts[1], 16), int(parts[2], 16)
        data = bytes([int(b, 16) for b in parts[3:]])
    except ValueError:
        return None
    return (arbitration_id, data) if len(data) == dlc else None


class SocketcandServer:
    """A socketcand rawmode server for one bus on 127.0.0.1:port (one thread per client)."""

    def __init__(self, bank: MotorBank, channel: str, port: int, host: str = '127.0.0.1',
                 thread_priority: int = 0):
        self.bank = bank
        self.channel = channel
        self.thread_priority = thread_priority  # of the threads that answer (like firmware)
        self.scheduling_errors = []
        self.reply_gaps = GapMeter()  # real time between two answers to a client
        self._listener = socket.create_server((host, port), reuse_port=False)
        self._listener.settimeout(0.2)
        self.port = self._listener.getsockname()[1]
        self._clients: dict[socket.socket, queue.Queue] = {}  # rawmode clients
        self._send_locks: dict[socket.socket, threading.Lock] = {}  # one writer at a time
        self.frames_dropped = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.bad_commands = 0
        self._thread = threading.Thread(target=self._accept, name='mock-socketcand', daemon=True)
        self._thread.start()

    def _accept(self) -> None:
        # every thread of the emulator is real-time: a normal one holding the GIL while a
        # CPU hog preempts it would stall the others (priority inversion)
        try_promote_thread(self.thread_priority, self.scheduling_errors)
        while not self._stop.is_set():
            try:
                conn, _ = self._listener.accept()
            except (TimeoutError, OSError):
                continue
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            threading.Thread(target=self._serve, args=(conn,), daemon=True,
                             name='mock-socketcand-client').start()

    def _sender(self, conn: socket.socket, out: queue.Queue) -> None:
        """Send queued frames to one client; a blocked client only loses its own frames."""
        try_promote_thread(self.thread_priority, self.scheduling_errors)
        while not self._stop.is_set():
            try:
                packet = out.get(timeout=0.2)
            except queue.Empty:
                continue
            if packet is None:
                return
            try:
                with self._send_locks[conn]:
                    conn.sendall(packet)
            except (OSError, KeyError):
                self.frames_dropped += 1

    def _serve(self, conn: socket.socket) -> None:
        try_promote_thread(self.thread_priority, self.scheduling_errors)
        buffer = ''
        rawmode = False
        try:
            conn.sendall(b'< hi >')
            conn.settimeout(0.2)
            while not self._stop.is_set():
                try:
                    chunk = conn.recv(4096)
                except TimeoutError:
                    continue
                if not chunk:
                    break
                buffer += chunk.decode('ascii', errors='replace')
                replies = []
                while '>' in buffer:
                    head, buffer = buffer.split('>', 1)
                    start = head.find('<')
                    if start < 0:
                        self.bad_commands += 1
                        continue
                    rawmode = self._command(conn, head[start + 1:].strip(), rawmode, replies)
                if replies:
                    self._reply(conn, replies)
        except OSError:
            pass
        finally:
            with self._lock:
                out = self._clients.pop(conn, None)
                self._send_locks.pop(conn, None)
            if out is not None:
                out.put(None)
            conn.close()

    def _reply(self, conn: socket.socket, replies: list) -> None:
        """The answers to one received chunk: straight back to the client that sent it, in
        one write from this thread (like a motor answering at once), and queued for every
        other client (they hear the bus too)."""
        stamp = time.time()
        self.reply_gaps.note()
        packet = b''.join(format_frame(arb_id, data, stamp) for arb_id, data in replies)
        with self._send_locks[conn]:
            conn.sendall(packet)
        with self._lock:
            others = [out for c, out in self._clients.items() if c is not conn]
        for out in others:
            try:
                out.put_nowait(packet)
            except queue.Full:
                self.frames_dropped += 1

    def _command(self, conn: socket.socket, command: str, rawmode: bool,
                 replies: list) -> bool:
        if command == f'open {self.channel}':
            conn.sendall(b'< ok >')
            return rawmode
        if command == 'rawmode':
            conn.sendall(b'< ok >')
            out = queue.Queue(maxsize=SEND_QUEUE_FRAMES)
            with self._lock:
                self._clients[conn] = out
                self._send_locks[conn] = threading.Lock()
            threading.Thread(target=self._sender, args=(conn, out), daemon=True,
                             name='mock-socketcand-send').start()
            return True
        parsed = parse_send(command) if rawmode else None
        if parsed is None:
            self.bad_commands += 1
            return rawmode
        replies.extend(self.bank.handle_frame(*parsed))
        return rawmode

    def send(self, arbitration_id: int, data: bytes) -> None:
        """Queue a frame for every client in rawmode (a bus: everyone hears it). Never blocks:
        the receive side keeps reading, so a slow client cannot stall the others or itself."""
        packet = format_frame(arbitration_id, data, time.time())
        with self._lock:
            queues = list(self._clients.values())
        for out in queues:
            try:
                out.put_nowait(packet)
            except queue.Full:
                self.frames_dropped += 1

    def close(self) -> None:
        """Stop accepting and close every connection."""
        self._stop.set()
        self._thread.join(timeout=1.0)
        self._listener.close()
        with self._lock:
            for conn, out in self._clients.items():
                out.put(None)
                conn.close()
            self._clients.clear()
