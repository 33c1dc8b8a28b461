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
            # python-can warns on every TCP read that splits a frame (normal on a stream)
            logging.getLogger('can.interfaces.socketcand.socketcand').setLevel(logging.ERROR)
            return can.Bus(interface='socketcand', channel=channel, host=host, port=int(port),
                           tcp_tune=True)
        if interface == 'virtual':
            return can.Bus(interface='virtual', channel=channel, receive_own_messages=False)
        return can.Bus(interface='socketcan', channel=channel)
    except (OSError, can.CanError) as err:
        raise DeviceConfigError(f'can_interface {interface!r} channel {channel!r}: '
                                f'cannot open ({err})') from err
