"""CDR bytes of the loop's hot message types, as rclpy's `serialize_message` writes them (but
with the alignment padding zeroed, which rclpy leaves uninitialised), at a third of its cost
(the in-process recorder serializes every message the loop publishes, about ten per 1 ms
cycle).

Encoding: the 4-byte encapsulation header CDR_LE (00 01 00 00), then the fields in order,
little endian, each primitive aligned to its own size counted from the end of that header
(XCDR1, what Fast DDS writes for ROS 2); a string is a uint32 length including its NUL, the
UTF-8 bytes and the NUL; a sequence is a uint32 count and its elements (no padding before
the elements of an empty one).

`serialize(msg, fallback)` handles sensor_msgs/JointState, geometry_msgs/WrenchStamped and
geometry_msgs/PoseStamped by duck typing (no ROS type is imported here) and hands every other
message to `fallback` (rclpy's serialize_message). test/bag/test_cdr.py compares them
byte for byte outside the padding and reads ours back with rclpy and with rosbags.

`read_joint_state(data)` and `read_wrench_stamped(data)` go the other way for the session
tools (a bag of a 1 kHz session holds about 7000 of them per second): plain tuples, no
message objects, a tenth of rclpy's deserialize_message; bytes that are not such a message
raise `CdrError`.
"""

import array
import struct
import sys

ENCAPSULATION = b'\x00\x01\x00\x00'
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_DOUBLES = {n: struct.Struct(f'<{n}d') for n in (6, 7)}
_NATIVE_LE = sys.byteorder == 'little'
MAX_CACHED = 64  # header/name layouts kept (a publisher normally has one)
_prefixes = {}  # (frame_id, names) -> CDR of frame_id and names (after the stamp)


def _string(text: str) -> bytes:
    """A CDR string at a 4-aligned offset: length with the NUL, bytes, NUL (no padding)."""
    raw = text.encode()
    return _U32.pack(len(raw) + 1) + raw + b'\x00'


def _pad(offset: int, size: int) -> bytes:
    return b'\x00' * (-offset % size)


def _strings_after_stamp(frame_id: str, names=None) -> bytes:
    """frame_id (and a sequence of names) starting at offset 8, right after the stamp."""
    out = _string(frame_id)
    if names is not None:
        out += _pad(8 + len(out), 4) + _U32.pack(len(names))
        for name in names:
            out += _pad(8 + len(out), 4) + _string(name)
    return out


def _prefix(frame_id: str, names) -> bytes:
    key = (frame_id, names)
    prefix = _prefixes.get(key)
    if prefix is None:
        prefix = _strings_after_stamp(frame_id, names)
        if len(_prefixes) < MAX_CACHED:
            _prefixes[key] = prefix
    return prefix


def joint_state(msg) -> bytes:
    """sensor_msgs/JointState: header, name[], position[], velocity[], effort[]."""
    header = msg.header
    stamp = header.stamp
    parts = [ENCAPSULATION, _STAMP.pack(stamp.sec, stamp.nanosec),
             _prefix(header.frame_id, tuple(msg.name))]
    offset = 8 + len(parts[2])
    for values in (msg.position, msg.velocity, msg.effort):
        n = len(values)
        if offset % 4:
            parts.append(_pad(offset, 4))
            offset += -offset % 4
        parts.append(_U32.pack(n))
        offset += 4
        if n:
            if offset % 8:
                parts.append(b'\x00\x00\x00\x00')  # offset is 4-aligned here
                offset += 4
            parts.append(_doubles(values))
            offset += 8 * n
    return b''.join(parts)


def _doubles(values) -> bytes:
    """float64[] as little-endian bytes (rclpy holds them in an array.array('d'))."""
    if _NATIVE_LE and isinstance(values, array.array) and values.typecode == 'd':
        return values.tobytes()
    return struct.pack(f'<{len(values)}d', *values)


def _stamped_doubles(header, values: tuple) -> bytes:
    stamp = header.stamp
    frame = _prefix(header.frame_id, None)
    return b''.join((ENCAPSULATION, _STAMP.pack(stamp.sec, stamp.nanosec), frame,
                     _pad(8 + len(frame), 8), _DOUBLES[len(values)].pack(*values)))


def wrench_stamped(msg) -> bytes:
    """geometry_msgs/WrenchStamped: header, force (x y z), torque (x y z)."""
    f, m = msg.wrench.force, msg.wrench.torque
    return _stamped_doubles(msg.header, (f.x, f.y, f.z, m.x, m.y, m.z))


def pose_stamped(msg) -> bytes:
    """geometry_msgs/PoseStamped: header, position (x y z), orientation (x y z w)."""
    p, o = msg.pose.position, msg.pose.orientation
    return _stamped_doubles(msg.header, (p.x, p.y, p.z, o.x, o.y, o.z, o.w))


ENCODERS = {('sensor_msgs.msg._joint_state', 'JointState'): joint_state,
            ('geometry_msgs.msg._wrench_stamped', 'WrenchStamped'): wrench_stamped,
            ('geometry_msgs.msg._pose_stamped', 'PoseStamped'): pose_stamped}
_by_class = {}  # message class -> encoder or None


def serialize(msg, fallback) -> bytes:
    """The CDR bytes of msg: by the encoders above when its type is one of theirs, else
    fallback(msg)."""
    cls = type(msg)
    encoder = _by_class.get(cls, False)
    if encoder is False:
        encoder = _by_class[cls] = ENCODERS.get((cls.__module__, cls.__name__))
    return fallback(msg) if encoder is None else encoder(msg)


# -- reading ----------------------------------------------------------------------------------
class CdrError(ValueError):
    """The bytes are not a little-endian CDR message of the expected type."""


_U32_AT = _U32.unpack_from
_STAMP_AT = _STAMP.unpack_from


def _body(data: bytes) -> memoryview:
    if data[:2] != ENCAPSULATION[:2]:
        raise CdrError(f'not CDR_LE (encapsulation {bytes(data[:4]).hex()})')
    return memoryview(data)[4:]


def _read_string(body: memoryview, offset: int) -> tuple[str, int]:
    """The string at offset (4-aligned already) and the offset after it."""
    (n,) = _U32_AT(body, offset)
    end = offset + 4 + n
    if n == 0 or end > len(body):
        raise CdrError(f'string of {n} bytes at {offset} past the end ({len(body)})')
    return bytes(body[offset + 4:end - 1]).decode(), end


def _read_doubles(body: memoryview, offset: int) -> tuple[tuple, int]:
    """A float64 sequence at offset: its values and the offset after it."""
    offset += -offset % 4
    (n,) = _U32_AT(body, offset)
    offset += 4
    if not n:
        return (), offset
    offset += -offset % 8
    end = offset + 8 * n
    if end > len(body):
        raise CdrError(f'{n} doubles at {offset} past the end ({len(body)})')
    return struct.unpack_from(f'<{n}d', body, offset), end


def _read_header(data: bytes) -> tuple[memoryview, float, int]:
    """The body, the header's stamp [s] and the offset after its frame_id."""
    body = _body(data)
    sec, nanosec = _STAMP_AT(body, 0)
    _, offset = _read_string(body, 8)  # frame_id
    return body, sec + 1e-9 * nanosec, offset


def read_joint_state(data: bytes) -> tuple[float, tuple, tuple, tuple, tuple]:
    """sensor_msgs/JointState bytes -> (stamp [s], names, position, velocity, effort)."""
    try:
        body, stamp_s, offset = _read_header(data)
        offset += -offset % 4
        (count,) = _U32_AT(body, offset)
        offset += 4
        names = []
        for _ in range(count):
            offset += -offset % 4
            name, offset = _read_string(body, offset)
            names.append(name)
        position, offset = _read_doubles(body, offset)
        velocity, offset = _read_doubles(body, offset)
        effort, _ = _read_doubles(body, offset)
    except (struct.error, UnicodeDecodeError) as err:
        raise CdrError(f'JointState: {err}') from None
    return stamp_s, tuple(names), position, velocity, effort


def read_wrench_stamped(data: bytes) -> tuple[float, tuple]:
    """geometry_msgs/WrenchStamped bytes -> (stamp [s], (fx, fy, fz, tx, ty, tz))."""
    try:
        body, stamp_s, offset = _read_header(data)
        offset += -offset % 8
        values = _DOUBLES[6].unpack_from(body, offset)
    except (struct.error, UnicodeDecodeError) as err:
        raise CdrError(f'WrenchStamped: {err}') from None
    return stamp_s, values
