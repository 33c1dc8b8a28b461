"""ATI Net F/T RDT packets against bytes computed by hand (big-endian)."""

import pytest

from exo_teleop.devices import rdt
from exo_teleop.devices.errors import MalformedFrameError


def test_start_request_hand_written():
    assert rdt.encode_request(rdt.CMD_START_REALTIME, 0) == bytes.fromhex('1234000200000000')
    assert rdt.encode_request(rdt.CMD_STOP, 10) == bytes.fromhex('123400000000000A')
    assert rdt.decode_request(bytes.fromhex('1234004200000000')) == (rdt.CMD_SET_BIAS, 0)


def test_record_decode_hand_written():
    packet = bytes.fromhex('00000001' '00000002' '80020000' '000F4240' 'FFFFFFFE'
                           '00000003' '00000004' '00000005' 'FFFFFFFA')
    record = rdt.decode_record(packet)
    assert (record.rdt_sequence, record.ft_sequence) == (1, 2)
    assert record.status & rdt.STATUS_SATURATION and record.status & rdt.STATUS_ERROR
    assert record.counts == (1_000_000, -2, 3, 4, 5, -6)
    assert record.wrench(1e6, 1e3) == pytest.approx((1.0, -2e-6, 3e-6, 4e-3, 5e-3, -6e-3))
    assert rdt.encode_record(1, 2, 0x80020000, record.counts) == packet


def test_counts_are_clipped_to_int32():
    packet = rdt.encode_record(0, 0, 0, [1e12, -1e12, 0, 0, 0, 0])
    assert rdt.decode_record(packet).counts[:2] == (2 ** 31 - 1, -2 ** 31)


@pytest.mark.parametrize('data', [b'', bytes(35), bytes(37), bytes(8)])
def test_wrong_length_records_raise(data):
    with pytest.raises(MalformedFrameError):
        rdt.decode_record(data)


def test_bad_requests_raise():
    with pytest.raises(MalformedFrameError, match='header'):
        rdt.decode_request(bytes.fromhex('4321000200000000'))
    with pytest.raises(MalformedFrameError, match='command'):
        rdt.decode_request(bytes.fromhex('1234777700000000'))


def test_sequence_gap():
    assert rdt.sequence_gap(None, 5) == 0
    assert rdt.sequence_gap(5, 6) == 0
    assert rdt.sequence_gap(5, 9) == 3
    assert rdt.sequence_gap(5, 5) == -1 and rdt.sequence_gap(9, 5) == -1
    assert rdt.sequence_gap(0xFFFFFFFF, 0) == 0  # wrap-around
