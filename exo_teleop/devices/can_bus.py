"""CAN transports by name (python-can): `socketcan` (production, can0), `virtual` (one
process), `socketcand` (TCP to a socketcand daemon, e.g. the mock on 127.0.0.1)."""

import binascii
import collections
import logging
import queue
import select
import socket
import time

import can
from can.interfaces.socketcand.socketcand import SocketCanDaemonBus
from can.interfaces.virtual import VirtualBus as _PythonCanVirtualBus

from .errors import DeviceConfigError

INTERFACES = ('socketcan', 'virtual', 'socketcand')


class VirtualBus(_PythonCanVirtualBus):
    """python-can's `virtual` bus (the same channels: it talks to plain python-can virtual
    buses), with one change: each receiver's copy of a frame is built field by field instead
    of by `copy.deepcopy` (37 -> 13 us a frame here; a lockstep cycle sends 8)."""

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        data = bytes(msg.data)
        all_sent = True
        for bus_queue in self.channel:
            if bus_queue is self.queue and not self.receive_own_messages:
                continue
            copy = can.Message(
                timestamp=timestamp, arbitration_id=msg.arbitration_id,
                is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
                is_error_frame=msg.is_error_frame, channel=self.channel_id, dlc=msg.dlc,
                data=data, is_fd=msg.is_fd, is_rx=bus_queue is not self.queue,
                bitrate_switch=msg.bitrate_switch,
                error_state_indicator=msg.error_state_indicator)
            try:
                bus_queue.put(copy, block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError('Could not send message to one or more recipients')


MAX_PENDING_TEXT = 200  # bytes without a closing '>' before they are dropped as malformed


def parse_frames(text: bytes, channel: str = '') -> tuple[list[can.Message], bytes]:
    """socketcand rawmode text -> (the frames in it, the unfinished rest).

    `< frame ID SECS.USECS DATAHEX >` is a frame (an id of 3 hex digits is a standard one);
    `< error ... >` and a `< frame ... >` that does not parse come out as error frames (the
    receiver counts them as malformed); anything else between `<` and `>` (`< ok >`) is
    skipped. Text before a `<` is dropped, as is an unfinished rest over MAX_PENDING_TEXT."""
    frames = []
    *items, text = text.split(b'>')
    for item in items:
        start = item.find(b'<')
        fields = item[start + 1:].split() if start >= 0 else [b'error']
        if not fields or fields[0] not in (b'frame', b'error'):
            continue
        try:
            if fields[0] != b'frame' or len(fields) not in (3, 4):
                raise ValueError(fields[0])
            data = binascii.unhexlify(fields[3]) if len(fields) == 4 else b''
            frames.append(can.Message(
                timestamp=float(fields[2]), arbitration_id=int(fields[1], 16), data=data,
                dlc=len(data), is_extended_id=len(fields[1]) != 3, is_rx=True,
                channel=channel))
        except (ValueError, binascii.Error):
            frames.append(can.Message(timestamp=0.0, is_error_frame=True, data=b'\0', dlc=1,
                                      is_rx=True, channel=channel))  # no stamp in it
    if len(text) > MAX_PENDING_TEXT:
        text = b''
    return frames, text


class SocketcandBus(SocketCanDaemonBus):
    """python-can's socketcand client (its handshake, send and shutdown) with a receive of
    its own: parse_frames over bytes. python-can 4.6's decodes to str, logs each message at
    debug level (the f-string built even when off) and re-slices its buffer per frame; that
    was about a tenth of a 1 kHz cycle of the driver here. A closed connection raises
    CanOperationError (python-can's returned no frame forever)."""

    def __init__(self, channel: str, host: str, port: int, tcp_tune: bool = True, **kwargs):
        super().__init__(channel=channel, host=host, port=port, tcp_tune=tcp_tune, **kwargs)
        self._sock = self._SocketCanDaemonBus__socket  # python-can's own socket, connected
        self._quickack = tcp_tune
        self._frames: collections.deque = collections.deque()
        self._text = b''

    def _recv_internal(self, timeout):
        if self._frames:
            return self._frames.popleft(), False
        try:
            if not select.select([self._sock], [], [], timeout)[0]:
                return None, False
            chunk = self._sock.recv(4096)
            if self._quickack:
                self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_QUICKACK, 1)
        except OSError as err:
            raise can.CanOperationError(f'socketcand receive failed: {err}') from err
        if not chunk:
            raise can.CanOperationError('socketcand closed the connection')
        frames, self._text = parse_frames(self._text + chunk, self.channel)
        self._frames.extend(frames)
        return (self._frames.popleft(), False) if self._frames else (None, False)


def open_bus(interface: str, channel: str, host: str = '127.0.0.1',
             port: int = 29536) -> can.BusABC:
    """Open a python-can bus; DeviceConfigError names the bad parameter."""
    if interface not in INTERFACES:
        raise DeviceConfigError(f'can_interface: must be one of {INTERFACES}, got {interface!r}')
    if not channel:
        raise DeviceConfigError('can_channel: must not be empty')
    try:
        if interface == 'socketcand':
            # python-can warns on every TCP read that splits a frame (normal on a stream), and
            # logs a traceback for a failed receive that MitMotorChain reports in one line
            logging.getLogger('can.interfaces.socketcand.socketcand').setLevel(logging.CRITICAL)
            return SocketcandBus(channel=channel, host=host, port=int(port), tcp_tune=True)
        if interface == 'virtual':
            return VirtualBus(channel=channel, receive_own_messages=False)
        return can.Bus(interface='socketcan', channel=channel)
    except (OSError, can.CanError) as err:
        raise DeviceConfigError(f'can_interface {interface!r} channel {channel!r}: '
                                f'cannot open ({err})') from err


def send_all(bus: can.BusABC, messages: list) -> None:
    """Send frames in order. On a socketcand bus they go out in one TCP write (python-can
    4.6's `_tcp_send`; per frame that is one sendall + one setsockopt each, ~1/4 of a 1 kHz
    cycle on this machine); any other bus sends them one by one."""
    tcp_send = getattr(bus, '_tcp_send', None)
    if tcp_send is not None and len(messages) > 1:
        from can.interfaces.socketcand.socketcand import convert_can_message_to_ascii_message
        tcp_send(''.join(convert_can_message_to_ascii_message(m) for m in messages))
        return
    for msg in messages:
        bus.send(msg)
