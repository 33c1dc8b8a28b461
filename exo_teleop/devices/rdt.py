"""ATI Net F/T Raw Data Transfer (RDT) over UDP, pure bytes (big-endian).

Request, 8 bytes:  u16 0x1234 | u16 command | u32 sample_count (0 = infinite)
Record, 36 bytes:  u32 rdt_sequence | u32 ft_sequence | u32 status | i32 Fx Fy Fz Tx Ty Tz
Forces [N] = counts / counts_per_force, torques [N m] = counts / counts_per_torque.
"""

import struct
from dataclasses import dataclass

from .errors import MalformedFrameError

RDT_PORT = 49152
HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START_REALTIME = 0x0002
CMD_START_BUFFERED = 0x0003
CMD_RESET_LATCH = 0x0041
CMD_SET_BIAS = 0x0042
COMMANDS = {CMD_STOP, CMD_START_REALTIME, CMD_START_BUFFERED, CMD_RESET_LATCH, CMD_SET_BIAS}

STATUS_ERROR = 0x80000000  # summary bit
STATUS_SATURATION = 0x00020000  # transducer saturation or A/D error
STATUS_LATCHED = 0x00010000  # monitor condition latched

_REQUEST = struct.Struct('>HHI')
_RECORD = struct.Struct('>III6i')
REQUEST_SIZE = _REQUEST.size  # 8
RECORD_SIZE = _RECORD.size  # 36
COUNTS_MAX = 2 ** 31 - 1


@dataclass(frozen=True)
class RdtRecord:
    """One RDT record: sequence numbers, status word and the six raw counts."""

    rdt_sequence: int
    ft_sequence: int
    status: int
    counts: tuple

    def wrench(self, counts_per_force: float, counts_per_torque: float) -> tuple:
        """(Fx, Fy, Fz [N], Tx, Ty, Tz [N m])."""
        c = self.counts
        return (c[0] / counts_per_force, c[1] / counts_per_force, c[2] / counts_per_force,
                c[3] / counts_per_torque, c[4] / counts_per_torque, c[5] / counts_per_torque)


def encode_request(command: int, sample_count: int = 0) -> bytes:
    """8-byte request to the sensor."""
    return _REQUEST.pack(HEADER, command, sample_count)


def decode_request(data: bytes) -> tuple[int, int]:
    """(command, sample_count) of a request (the sensor's side)."""
    if len(data) != REQUEST_SIZE:
        raise MalformedFrameError(f'RDT request must have 8 bytes, got {len(data)}')
    header, command, count = _REQUEST.unpack(data)
    if header != HEADER:
        raise MalformedFrameError(f'RDT request header must be 0x1234, got {header:#06x}')
    if command not in COMMANDS:
        raise MalformedFrameError(f'unknown RDT command {command:#06x}')
    return command, count


def encode_record(rdt_sequence: int, ft_sequence: int, status: int, counts) -> bytes:
    """36-byte record (the sensor's side); counts are clipped to int32."""
    clipped = [max(-COUNTS_MAX - 1, min(COUNTS_MAX, int(round(c)))) for c in counts]
    return _RECORD.pack(rdt_sequence & 0xFFFFFFFF, ft_sequence & 0xFFFFFFFF,
                        status & 0xFFFFFFFF, *clipped)


def decode_record(data: bytes) -> RdtRecord:
    """Decode a 36-byte record; any other length raises MalformedFrameError."""
    if len(data) != RECORD_SIZE:
        raise MalformedFrameError(f'RDT record must have 36 bytes, got {len(data)}')
    values = _RECORD.unpack(data)
    return RdtRecord(values[0], values[1], values[2], tuple(values[3:]))


def sequence_gap(previous: int | None, current: int) -> int:
    """Packets lost between two rdt_sequence values (mod 2^32); <= -1 means out of order."""
    if previous is None:
        return 0
    diff = (current - previous) & 0xFFFFFFFF
    if diff == 0 or diff > 0x7FFFFFFF:
        return -1
    return diff - 1
