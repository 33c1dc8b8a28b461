"""The transports by name: bad names, and the virtual bus against python-can's own."""

import itertools

import can
import pytest

from exo_teleop.devices.can_bus import VirtualBus, open_bus
from exo_teleop.devices.errors import DeviceConfigError

_channels = itertools.count()


@pytest.fixture
def channel():
    return f'can_bus_{next(_channels)}'


def test_bad_interface_and_empty_channel_name_the_parameter():
    with pytest.raises(DeviceConfigError, match='can_interface'):
        open_bus('vcan', 'can0')
    with pytest.raises(DeviceConfigError, match='can_channel'):
        open_bus('virtual', '')


def test_a_frame_reaches_a_plain_python_can_virtual_bus_unchanged(channel):
    ours = open_bus('virtual', channel)
    theirs = can.Bus(interface='virtual', channel=channel, receive_own_messages=False)
    try:
        assert isinstance(ours, VirtualBus)
        sent = can.Message(arbitration_id=0x123, data=bytes.fromhex('7FFF7FF0000007FF'),
                           is_extended_id=False)
        ours.send(sent)
        got = theirs.recv(1.0)
        assert got.arbitration_id == 0x123 and not got.is_extended_id
        assert bytes(got.data) == bytes.fromhex('7FFF7FF0000007FF') and got.dlc == 8
        assert got.is_rx and got.channel == channel
        assert not (got.is_remote_frame or got.is_error_frame or got.is_fd)
        # a copy, as python-can's deepcopy gives: the sender's buffer is not shared
        sent.data[0] = 0
        assert got.data[0] == 0x7F
        assert got is not sent
        # and back: python-can's bus to ours
        theirs.send(can.Message(arbitration_id=0x1ABCDE, data=b'\x01\x02', is_extended_id=True))
        back = ours.recv(1.0)
        assert back.arbitration_id == 0x1ABCDE and back.is_extended_id
        assert bytes(back.data) == b'\x01\x02'
    finally:
        ours.shutdown()
        theirs.shutdown()


def test_own_frames_only_when_asked_and_every_receiver_gets_its_own_copy(channel):
    quiet = VirtualBus(channel=channel, receive_own_messages=False)
    echo = VirtualBus(channel=channel, receive_own_messages=True)
    other = can.Bus(interface='virtual', channel=channel)
    try:
        quiet.send(can.Message(arbitration_id=1, data=b'\xAA', is_extended_id=False))
        assert quiet.recv(0.0) is None
        a, b = echo.recv(1.0), other.recv(1.0)
        assert a is not b and bytes(a.data) == bytes(b.data) == b'\xAA'
        echo.send(can.Message(arbitration_id=2, data=b'', is_extended_id=False))
        own = echo.recv(1.0)
        assert own.arbitration_id == 2 and not own.is_rx
    finally:
        for bus in (quiet, echo, other):
            bus.shutdown()


def test_a_full_receiver_queue_is_an_error_not_a_silent_loss(channel):
    sender = VirtualBus(channel=channel, receive_own_messages=False)
    receiver = can.Bus(interface='virtual', channel=channel, rx_queue_size=1)
    try:
        sender.send(can.Message(arbitration_id=1, data=b'', is_extended_id=False))
        with pytest.raises(can.CanOperationError):
            sender.send(can.Message(arbitration_id=1, data=b'', is_extended_id=False),
                        timeout=0.01)
    finally:
        sender.shutdown()
        receiver.shutdown()


def test_socketcand_text_parses_into_frames_across_reads():
    """Hand-written socketcand rawmode text: two frames in one read, a third split over two
    reads, an `< ok >` skipped, an extended id (8 hex digits), a frame without data, a
    frame that does not parse and text without an opening `<` (each an error frame)."""
    from exo_teleop.devices.can_bus import MAX_PENDING_TEXT, parse_frames
    first = (b'< frame 001 1700000000.250000 01FF7E >< ok >< frame 12345678 1.5  >'
             b'< frame 002 2.000000 0A')
    frames, rest = parse_frames(first, 'can0')
    assert [(f.arbitration_id, bytes(f.data), f.timestamp, f.is_extended_id) for f in frames] \
        == [(0x001, b'\x01\xff\x7e', 1700000000.25, False), (0x12345678, b'', 1.5, True)]
    assert all(f.channel == 'can0' and not f.is_error_frame and f.dlc == len(f.data)
               for f in frames)
    assert rest == b'< frame 002 2.000000 0A'
    frames, rest = parse_frames(rest + b'0B >< frame 0x9 nan? zz >junk >', 'can0')
    assert (frames[0].arbitration_id, bytes(frames[0].data)) == (0x002, b'\x0a\x0b')
    assert [f.is_error_frame for f in frames] == [False, True, True] and rest == b''
    # an unfinished rest longer than any frame is dropped
    assert parse_frames(b'< frame ' + b'0' * MAX_PENDING_TEXT)[1] == b''


def test_the_socketcand_bus_talks_to_the_mock_server_over_tcp():
    """SocketcandBus against the mock's socketcand server on 127.0.0.1 (another thread): the
    handshake, a command out, the emulated motor's reply back; the server closing is an
    error, not an endless wait."""
    from exo_teleop.devices import mit
    from exo_teleop.devices.can_bus import SocketcandBus
    from exo_teleop.devices.motors import MotorConfig
    from exo_teleop.mock.can_servers import SocketcandServer
    from exo_teleop.mock.mit_firmware import MotorBank
    bank = MotorBank([MotorConfig(joint='elbow', motor_id=4, channel='can0')])
    server = SocketcandServer(bank, 'can0', port=0)
    bus = open_bus('socketcand', 'can0', port=server.port)
    try:
        assert isinstance(bus, SocketcandBus)
        bus.send(can.Message(arbitration_id=4, data=mit.ENTER_MOTOR_MODE, is_extended_id=False))
        reply = bus.recv(2.0)
        assert reply is not None and reply.data[0] == 4 and len(reply.data) == 8
        server.close()
        with pytest.raises(can.CanError):
            for _ in range(50):
                bus.recv(0.1)
    finally:
        bus.shutdown()
