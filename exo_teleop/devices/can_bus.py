"""CAN transports by name (python-can): `socketcan` (production, can0), `virtual` (one
process), `socketcand` (TCP to a socketcand daemon, e.g. the mock on 127.0.0.1)."""

import logging

import can

from .errors import DeviceConfigError

INTERFACES = ('socketcan', 'virtual', 'socketcand')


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
            return can.Bus(interface='virtual', channel=channel, receive_own_messages=False)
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
