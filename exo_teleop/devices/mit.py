"""MIT-mode CAN actuator protocol (T-motor / CubeMars AK series and compatible), pure bytes.

Command, 8 bytes, standard id = motor id:
    [p15..8, p7..0, v11..4, v3..0<<4 | kp11..8, kp7..0, kd11..4, kd3..0<<4 | t11..8, t7..0]
Reply, 8 bytes: [id, p15..8, p7..0, v11..4, v3..0<<4 | t11..8, t7..0, temperature, error]
Position 16 bit, the rest 12 bit, each a linear map of [min, max] (MIT Cheetah firmware):
    u = int((clip(x) - min) * (2^bits - 1) / (max - min)),  x = u (max - min) / (2^bits - 1) + min
Special frames: FF x7 then FC (enter motor mode), FD (exit), FE (set zero).
"""

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

from .errors import DeviceConfigError, MalformedFrameError

ENTER_MOTOR_MODE = bytes([0xFF] * 7 + [0xFC])
EXIT_MOTOR_MODE = bytes([0xFF] * 7 + [0xFD])
SET_ZERO = bytes([0xFF] * 7 + [0xFE])
SPECIAL_FRAMES = {ENTER_MOTOR_MODE: 'enter', EXIT_MOTOR_MODE: 'exit', SET_ZERO: 'zero'}

ERROR_CODES = {
    0: 'no error',
    1: 'over-temperature',
    2: 'over-current',
    3: 'over-voltage',
    4: 'under-voltage',
    5: 'encoder fault',
    6: 'phase current imbalance',
}


@dataclass(frozen=True)
class MotorRanges:
    """Field ranges: p in +-p_max [rad], v +-v_max [rad/s], t +-t_max [N m], kp/kd from 0.

    Defaults are the AK10-9's.
    """

    p_max: float = 12.5
    v_max: float = 50.0
    t_max: float = 65.0
    kp_max: float = 500.0
    kd_max: float = 5.0

    def __post_init__(self):
        for name in ('p_max', 'v_max', 't_max', 'kp_max', 'kd_max'):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise DeviceConfigError(f'{name}: must be a finite number > 0, got {value!r}')


class MitCommand(NamedTuple):
    """A decoded command: position [rad], velocity [rad/s], gains, feed-forward torque [N m]."""

    p: float
    v: float
    kp: float
    kd: float
    t_ff: float


class MitReply(NamedTuple):
    """A decoded reply: motor id (data[0]), p [rad], v [rad/s], t [N m], temperature, error."""

    motor_id: int
    p: float
    v: float
    t: float
    temperature_c: int
    error: int


def float_to_uint(x: float, x_min: float, x_max: float, bits: int) -> int:
    """Clip x to [x_min, x_max] and scale to an unsigned `bits`-bit integer. NaN raises."""
    if math.isnan(x):
        raise ValueError('NaN cannot be encoded')
    x = min(max(x, x_min), x_max)
    return int((x - x_min) * ((1 << bits) - 1) / (x_max - x_min))


def uint_to_float(u: int, x_min: float, x_max: float, bits: int) -> float:
    """Inverse of float_to_uint (to within one quantum)."""
    return u * (x_max - x_min) / ((1 << bits) - 1) + x_min


def encode_command(p: float, v: float, kp: float, kd: float, t_ff: float,
                   ranges: MotorRanges) -> bytes:
    """8-byte MIT command; out-of-range values are clipped, NaN raises ValueError."""
    for name, value in (('p', p), ('v', v), ('kp', kp), ('kd', kd), ('t_ff', t_ff)):
        if math.isnan(value):
            raise ValueError(f'{name}: NaN cannot be encoded')
    p_u = float_to_uint(p, -ranges.p_max, ranges.p_max, 16)
    v_u = float_to_uint(v, -ranges.v_max, ranges.v_max, 12)
    kp_u = float_to_uint(kp, 0.0, ranges.kp_max, 12)
    kd_u = float_to_uint(kd, 0.0, ranges.kd_max, 12)
    t_u = float_to_uint(t_ff, -ranges.t_max, ranges.t_max, 12)
    return bytes([
        p_u >> 8, p_u & 0xFF,
        v_u >> 4, ((v_u & 0xF) << 4) | (kp_u >> 8),
        kp_u & 0xFF,
        kd_u >> 4, ((kd_u & 0xF) << 4) | (t_u >> 8),
        t_u & 0xFF,
    ])


def torque_command(t_ff: float, ranges: MotorRanges) -> bytes:
    """Torque mode: kp = kd = 0, p = v = 0, t_ff = the torque [N m]. The same bytes as
    encode_command(0, 0, 0, 0, t_ff): the first six (p, v, kp, kd) depend on the ranges
    only, so only the torque's 12 bits are encoded per call (4 commands per cycle)."""
    if math.isnan(t_ff):
        raise ValueError('t_ff: NaN cannot be encoded')
    t_u = float_to_uint(t_ff, -ranges.t_max, ranges.t_max, 12)
    return _zero_gains_prefix(ranges) + bytes([t_u >> 8, t_u & 0xFF])  # kd = 0: no kd bits


@functools.cache
def _zero_gains_prefix(ranges: MotorRanges) -> bytes:
    """The first six bytes of a command with p = v = kp = kd = 0 (MotorRanges is frozen)."""
    return encode_command(0.0, 0.0, 0.0, 0.0, 0.0, ranges)[:6]


def decode_command(data: bytes, ranges: MotorRanges) -> MitCommand:
    """Decode an 8-byte command (the motor firmware's side)."""
    if len(data) != 8:
        raise MalformedFrameError(f'MIT command must have 8 bytes, got {len(data)}')
    p_u = (data[0] << 8) | data[1]
    v_u = (data[2] << 4) | (data[3] >> 4)
    kp_u = ((data[3] & 0xF) << 8) | data[4]
    kd_u = (data[5] << 4) | (data[6] >> 4)
    t_u = ((data[6] & 0xF) << 8) | data[7]
    return MitCommand(
        p=uint_to_float(p_u, -ranges.p_max, ranges.p_max, 16),
        v=uint_to_float(v_u, -ranges.v_max, ranges.v_max, 12),
        kp=uint_to_float(kp_u, 0.0, ranges.kp_max, 12),
        kd=uint_to_float(kd_u, 0.0, ranges.kd_max, 12),
        t_ff=uint_to_float(t_u, -ranges.t_max, ranges.t_max, 12),
    )


def encode_reply(motor_id: int, p: float, v: float, t: float, temperature_c: int,
                 error: int, ranges: MotorRanges) -> bytes:
    """8-byte reply (the motor firmware's side); values clipped to the ranges."""
    p_u = float_to_uint(p, -ranges.p_max, ranges.p_max, 16)
    v_u = float_to_uint(v, -ranges.v_max, ranges.v_max, 12)
    t_u = float_to_uint(t, -ranges.t_max, ranges.t_max, 12)
    return bytes([
        motor_id & 0xFF, p_u >> 8, p_u & 0xFF,
        v_u >> 4, ((v_u & 0xF) << 4) | (t_u >> 8), t_u & 0xFF,
        max(0, min(255, int(temperature_c))), error & 0xFF,
    ])


def decode_reply(data: bytes, ranges: MotorRanges, unbiased: bool = True) -> MitReply:
    """Decode an 8-byte reply; the motor is identified by data[0] (any arbitration id).

    The firmware encodes by truncation, so the value lies anywhere in [u, u + 1) quanta:
    `unbiased` decodes to the middle of that bin (u + 1/2). The firmware's own inverse (u,
    the protocol's formula) reads every value half a quantum low: -0.012 rad/s of velocity on an
    AK10-9, which Kd = 20 N m s/rad turns into a 0.24 N m torque offset on every joint.
    """
    if len(data) != 8:
        raise MalformedFrameError(f'MIT reply must have 8 bytes, got {len(data)}')
    half = 0.5 if unbiased else 0.0
    p_u = (data[1] << 8) | data[2]
    v_u = (data[3] << 4) | (data[4] >> 4)
    t_u = ((data[4] & 0xF) << 8) | data[5]
    return MitReply(
        motor_id=data[0],
        p=uint_to_float(p_u + half, -ranges.p_max, ranges.p_max, 16),
        v=uint_to_float(v_u + half, -ranges.v_max, ranges.v_max, 12),
        t=uint_to_float(t_u + half, -ranges.t_max, ranges.t_max, 12),
        temperature_c=data[6],
        error=data[7],
    )


def unwrap(previous_rad: float | None, raw_rad: float, p_max: float) -> float:
    """Multi-turn position: the reply wraps at +-p_max; pick the branch nearest `previous`."""
    if previous_rad is None:
        return raw_rad
    span = 2.0 * p_max
    return raw_rad + span * round((previous_rad - raw_rad) / span)


def frame_bits(dlc: int = 8, extended: bool = False, worst_case_stuffing: bool = True) -> int:
    """Bits on the wire of one data frame, including the 3-bit interframe space.

    Standard: 47 + 8 dlc bits (111 for 8 bytes); bit stuffing can add one bit per 4 of the
    34 + 8 dlc bits from SOF to CRC (24 for 8 bytes: 135 bits worst case).
    """
    fixed, stuffable = (67, 54) if extended else (47, 34)
    data_bits = 8 * dlc
    stuffing = (stuffable + data_bits - 1) // 4 if worst_case_stuffing else 0
    return fixed + data_bits + stuffing
