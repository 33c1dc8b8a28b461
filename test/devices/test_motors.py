"""MitMotorChain over python-can virtual buses: a bus that fails under a running chain."""

import errno
import itertools

import can
import pytest

from exo_teleop.devices.errors import DeviceError, DeviceIOError
from exo_teleop.devices.motors import MitMotorChain, MotorConfig

_channels = itertools.count()
ZERO_TORQUE = bytes.fromhex('7FFF7FF0000007FF')  # p=0, v=0, kp=kd=0, t=0 (test_mit.py)


class BrokenBus(can.BusABC):
    """A bus whose peer went away: every send and receive fails like a closed TCP socket."""

    def __init__(self, channel):
        super().__init__(channel=channel)
        self.channel_info = channel

    def send(self, msg, timeout=None):
        raise BrokenPipeError(errno.EPIPE, 'Broken pipe')

    def _recv_internal(self, timeout):
        # python-can 4.6's socketcand text: f'Failed to receive: {exc}  {format_exc()}'
        raise can.CanError('Failed to receive: [Errno 104] Connection reset by peer  '
                           'Traceback (most recent call last):\n  File "socketcand.py", '
                           'line 300, in _recv_internal\nConnectionResetError: ...')


@pytest.fixture
def two_buses():
    """Motors 1, 2 on a healthy virtual channel 'a'; motors 3, 4 on a broken channel 'b';
    plus a listener on 'a' that sees what the chain sends there."""
    name = f'motors_{next(_channels)}'
    healthy = can.Bus(interface='virtual', channel=name, receive_own_messages=False)
    listener = can.Bus(interface='virtual', channel=name, receive_own_messages=False)
    configs = [MotorConfig(joint=f'j{i}', motor_id=i, channel='a' if i <= 2 else 'b')
               for i in (1, 2, 3, 4)]
    chain = MitMotorChain(configs, {'a': healthy, 'b': BrokenBus('b')})
    yield chain, listener
    chain.close()
    listener.shutdown()


def test_a_failed_send_names_the_channel_and_the_other_bus_still_gets_its_frames(two_buses):
    chain, listener = two_buses
    with pytest.raises(DeviceIOError, match="CAN channel 'b': send failed.*Broken pipe") as info:
        chain.send_torques([0.0] * 4)
    assert isinstance(info.value, DeviceError) and isinstance(info.value, OSError)
    frames = [listener.recv(1.0) for _ in range(2)]
    assert [(f.arbitration_id, bytes(f.data)) for f in frames] == \
        [(1, ZERO_TORQUE), (2, ZERO_TORQUE)]
    assert chain.send_errors == {'a': 0, 'b': 1}


def test_a_failed_receive_is_one_line_naming_the_channel(two_buses):
    chain, _ = two_buses
    with pytest.raises(DeviceIOError, match="CAN channel 'b': receive failed") as info:
        chain.poll(0.0)
    assert str(info.value) == ("CAN channel 'b': receive failed (CanError: Failed to "
                               "receive: [Errno 104] Connection reset by peer)")
