"""MIT-mode frames against bytes computed by hand from the layout (AK10-9 ranges)."""

import math

import numpy as np
import pytest

from exo_teleop.devices import mit
from exo_teleop.devices.errors import DeviceConfigError, MalformedFrameError

AK10_9 = mit.MotorRanges()


def test_zero_torque_command_hand_computed():
    """p=0: int(12.5*65535/25)=32767=0x7FFF; v=0, t=0: int(2047.5)=0x7FF; kp=kd=0."""
    assert mit.torque_command(0.0, AK10_9) == bytes.fromhex('7FFF7FF0000007FF')


def test_torque_commands_hand_computed():
    """Torque mode (p = v = kp = kd = 0: 7FFF 7FF 000 000) with t = 6 N m: int(71*4095/130)
    = 2236 = 0x8BC; clipped at +-65: 0xFFF, 0x000. Ranges with t_max 18: t = 6 is
    int(24*4095/36) = 2730 = 0xAAA (the first six bytes do not depend on the ranges)."""
    assert mit.torque_command(6.0, AK10_9) == bytes.fromhex('7FFF7FF0000008BC')
    assert mit.torque_command(1e3, AK10_9) == bytes.fromhex('7FFF7FF000000FFF')
    assert mit.torque_command(-1e3, AK10_9) == bytes.fromhex('7FFF7FF000000000')
    small = mit.MotorRanges(p_max=4.0, v_max=30.0, t_max=18.0)
    assert mit.torque_command(6.0, small) == bytes.fromhex('7FFF7FF000000AAA')


def test_full_command_hand_computed():
    """p=1: int(13.5*65535/25)=35388=0x8A3C; v=-2: int(48*4095/100)=1965=0x7AD;
    kp=10: int(81.9)=0x051; kd=1: 819=0x333; t=6: int(71*4095/130)=2236=0x8BC."""
    frame = mit.encode_command(1.0, -2.0, 10.0, 1.0, 6.0, AK10_9)
    assert frame == bytes([0x8A, 0x3C, 0x7A, 0xD0, 0x51, 0x33, 0x38, 0xBC])


def test_extremes_and_clipping():
    top = mit.encode_command(12.5, 50.0, 500.0, 5.0, 65.0, AK10_9)
    assert top == bytes.fromhex('FFFFFFFFFFFFFFFF')
    assert mit.encode_command(-12.5, -50.0, 0.0, 0.0, -65.0, AK10_9) == bytes(8)
    assert mit.encode_command(99.0, 1e9, 1e4, 99.0, 1e3, AK10_9) == top  # clipped
    assert mit.encode_command(-99.0, -1e9, -5.0, -1.0, -1e3, AK10_9) == bytes(8)


def test_nan_is_rejected_by_name():
    with pytest.raises(ValueError, match='t_ff'):
        mit.torque_command(float('nan'), AK10_9)
    with pytest.raises(ValueError, match='kp'):
        mit.encode_command(0.0, 0.0, math.nan, 0.0, 0.0, AK10_9)


def test_command_round_trip_within_one_quantum():
    for t in (-65.0, -20.0, -0.5, 0.0, 3.3, 20.0, 65.0):
        cmd = mit.decode_command(mit.encode_command(0.5, -1.0, 20.0, 0.5, t, AK10_9), AK10_9)
        assert abs(cmd.t_ff - t) <= 130.0 / 4095
        assert abs(cmd.p - 0.5) <= 25.0 / 65535
        assert abs(cmd.v + 1.0) <= 100.0 / 4095


def test_reply_decode_hand_computed():
    """[id 3, p 0x8000, v 0x800, t 0x800, 40 degC, error 2]: the middle of each bin."""
    frame = bytes([0x03, 0x80, 0x00, 0x80, 0x08, 0x00, 0x28, 0x02])
    reply = mit.decode_reply(frame, AK10_9)
    assert reply.motor_id == 3 and reply.temperature_c == 40 and reply.error == 2
    assert reply.p == pytest.approx(32768.5 * 25 / 65535 - 12.5, abs=1e-12)
    assert reply.v == pytest.approx(2048.5 * 100 / 4095 - 50, abs=1e-12)
    assert reply.t == pytest.approx(2048.5 * 130 / 4095 - 65, abs=1e-12)
    assert mit.ERROR_CODES[reply.error] == 'over-current'
    biased = mit.decode_reply(frame, AK10_9, unbiased=False)  # the firmware's own inverse
    assert biased.v == pytest.approx(2048 * 100 / 4095 - 50, abs=1e-12)


def test_reply_decode_has_no_truncation_bias():
    """Values spread over many bins: the mean error is ~0 (the firmware's inverse: -1/2 q)."""
    quantum = 100.0 / 4095
    values = np.linspace(-0.9, 0.9, 2001)  # rad/s, many bins, not aligned to them
    errors, biased = [], []
    for v in values:
        frame = mit.encode_reply(1, 0.0, float(v), 0.0, 30, 0, AK10_9)
        errors.append(mit.decode_reply(frame, AK10_9).v - v)
        biased.append(mit.decode_reply(frame, AK10_9, unbiased=False).v - v)
    assert abs(np.mean(errors)) < 0.05 * quantum
    assert np.mean(biased) == pytest.approx(-0.5 * quantum, rel=0.05)
    assert np.max(np.abs(errors)) <= 0.5 * quantum + 1e-12


def test_reply_round_trip_and_bad_lengths():
    frame = mit.encode_reply(7, -3.2, 4.0, -12.0, 55, 0, AK10_9)
    reply = mit.decode_reply(frame, AK10_9)
    assert (reply.motor_id, reply.temperature_c, reply.error) == (7, 55, 0)
    assert abs(reply.p + 3.2) <= 25 / 65535 and abs(reply.t + 12.0) <= 130 / 4095
    for bad in (b'', bytes(7), bytes(9)):
        with pytest.raises(MalformedFrameError):
            mit.decode_reply(bad, AK10_9)
        with pytest.raises(MalformedFrameError):
            mit.decode_command(bad, AK10_9)


def test_special_frames_hand_written():
    assert mit.ENTER_MOTOR_MODE == bytes.fromhex('FFFFFFFFFFFFFFFC')
    assert mit.EXIT_MOTOR_MODE == bytes.fromhex('FFFFFFFFFFFFFFFD')
    assert mit.SET_ZERO == bytes.fromhex('FFFFFFFFFFFFFFFE')


def test_unwrap_multi_turn():
    p_max = 12.5
    assert mit.unwrap(None, 1.0, p_max) == 1.0
    assert mit.unwrap(12.4, -12.4, p_max) == pytest.approx(12.6)  # crossed +p_max
    assert mit.unwrap(-12.4 - 25.0, 12.4, p_max) == pytest.approx(-12.6 - 25.0)
    assert mit.unwrap(3.0, 3.1, p_max) == pytest.approx(3.1)


def test_frame_bits_and_bus_load_arithmetic():
    """8-byte standard frame: 111 bits nominal, 135 with worst-case stuffing."""
    assert mit.frame_bits(8, worst_case_stuffing=False) == 111
    assert mit.frame_bits(8) == 135
    # 4 motors x (command + reply) at 1 kHz on 1 Mbit/s: 89 % nominal, 108 % worst case
    assert 8000 * mit.frame_bits(8, worst_case_stuffing=False) / 1e6 == pytest.approx(0.888)


def test_bad_ranges_name_the_field():
    with pytest.raises(DeviceConfigError, match='t_max'):
        mit.MotorRanges(t_max=0.0)
    with pytest.raises(DeviceConfigError, match='p_max'):
        mit.MotorRanges(p_max=float('nan'))
