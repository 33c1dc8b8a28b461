"""CAN transports by name (python-can): `socketcan` (production, can0), `virtual` (one
process), `socketcand` (TCP to a socketcand daemon, e.g. the mock on 127.0.0.1)."""

import logging
import queue
import time

import can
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
            return can.Bus(interface='socketcand', channel=channel, host=host, port=int(port),
                           tcp_tune=True)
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
