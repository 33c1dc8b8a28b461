"""bag/cdr.py against a frame computed by hand, against rclpy's serialize_message (the same
bytes but for padding, which rclpy leaves uninitialised, and the junk it sometimes appends:
its buffer is the size it reserved), and read back by rclpy and by rosbags' own CDR reader
(independent of both)."""

import math
import random
import struct

import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from exo_teleop.bag import cdr

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

NAMES = ['a', 'bc', 'def', 'ghij', 'shoulder_1', 'elbow', 'ü', '']


def random_joint_state(rng: random.Random) -> JointState:
    msg = JointState()
    msg.header.stamp = Time(sec=rng.randint(-2**31, 2**31 - 1), nanosec=rng.randint(0, 10**9 - 1))
    msg.header.frame_id = rng.choice(NAMES)
    n = rng.randint(0, 5)
    msg.name = [rng.choice(NAMES) for _ in range(n)]
    for field in ('position', 'velocity', 'effort'):
        length = rng.choice([0, n, rng.randint(0, 7)])
        setattr(msg, field, [rng.uniform(-1e3, 1e3) for _ in range(length)])
    return msg


def assert_same_as_rclpy(msg, type_name: str) -> None:
    """Ours is rclpy's but for padding (zero in ours) and rclpy's tail; both readers give the
    message back."""
    ours, theirs = cdr.serialize(msg, serialize_message), serialize_message(msg)
    assert len(theirs) >= len(ours), (len(ours), len(theirs))
    same = all(a == b or a == 0 for a, b in zip(ours, theirs, strict=False))
    assert same, (ours.hex(), theirs.hex())
    assert repr(deserialize_message(ours, type(msg))) == repr(msg)
    back = TYPESTORE.deserialize_cdr(ours, type_name)
    assert back.header.frame_id == msg.header.frame_id
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == \
        (msg.header.stamp.sec, msg.header.stamp.nanosec)
    return back


def test_joint_states_match_rclpy_and_read_back():
    rng = random.Random(7)
    for _ in range(2000):
        msg = random_joint_state(rng)
        back = assert_same_as_rclpy(msg, 'sensor_msgs/msg/JointState')
        assert list(back.name) == list(msg.name)
        for field in ('position', 'velocity', 'effort'):
            assert list(getattr(back, field)) == list(getattr(msg, field))


def test_a_joint_state_matches_the_frame_computed_by_hand():
    msg = JointState(name=['q1'], position=[1.5], velocity=[], effort=[-2.0])
    msg.header.stamp = Time(sec=3, nanosec=4)
    msg.header.frame_id = 'ab'
    # offsets counted from the end of the 4-byte encapsulation header
    expected = (b'\x00\x01\x00\x00' + struct.pack('<iI', 3, 4)  # stamp at 0-7
                + struct.pack('<I', 3) + b'ab\x00' + b'\x00'  # frame_id 8-14, pad to 16
                + struct.pack('<I', 1) + struct.pack('<I', 3) + b'q1\x00'  # names 16-26
                + b'\x00' + struct.pack('<I', 1)  # pad to 28, position count 28-31
                + struct.pack('<d', 1.5)  # position at 32 (8-aligned)
                + struct.pack('<I', 0)  # empty velocity at 40: no padding, no elements
                + struct.pack('<I', 1) + struct.pack('<d', -2.0))  # count 44, double at 48
    assert cdr.serialize(msg, serialize_message) == expected


def test_wrenches_and_poses_match_rclpy_including_non_finite_values():
    rng = random.Random(8)
    specials = [math.nan, math.inf, -math.inf, -0.0, 5e-324]
    for i in range(500):
        w = WrenchStamped()
        w.header.frame_id = rng.choice(NAMES)
        w.header.stamp = Time(sec=rng.randint(0, 2**31 - 1), nanosec=rng.randint(0, 10**9 - 1))
        values = [rng.choice(specials) if rng.random() < 0.2 else rng.uniform(-50, 50)
                  for _ in range(7)]
        w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = values[:3]
        w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = values[3:6]
        p = PoseStamped()
        p.header = w.header
        p.pose.position.x, p.pose.position.y, p.pose.position.z = values[:3]
        o = p.pose.orientation
        o.x, o.y, o.z, o.w = values[3:]
        back = assert_same_as_rclpy(w, 'geometry_msgs/msg/WrenchStamped')
        f, m = back.wrench.force, back.wrench.torque
        assert same_floats([f.x, f.y, f.z, m.x, m.y, m.z], values[:6]), i
        back = assert_same_as_rclpy(p, 'geometry_msgs/msg/PoseStamped')
        q, o = back.pose.position, back.pose.orientation
        assert same_floats([q.x, q.y, q.z, o.x, o.y, o.z, o.w], values), i


def same_floats(a, b) -> bool:
    return struct.pack(f'<{len(a)}d', *a) == struct.pack(f'<{len(b)}d', *b)


def test_other_types_go_to_the_fallback():
    msg = Float64MultiArray(data=[1.0, 2.0])
    assert cdr.serialize(msg, lambda m: b'fallback') == b'fallback'
    assert cdr.serialize(msg, serialize_message) == serialize_message(msg)


def test_joint_states_and_wrenches_written_by_rclpy_read_back():
    """read_joint_state / read_wrench_stamped on rclpy's own bytes (not ours)."""
    rng = random.Random(9)
    for _ in range(2000):
        msg = random_joint_state(rng)
        stamp, names, *fields = cdr.read_joint_state(serialize_message(msg))
        assert stamp == msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        assert list(names) == list(msg.name)
        for field, values in zip(('position', 'velocity', 'effort'), fields, strict=True):
            assert list(values) == list(getattr(msg, field)), field
    for _ in range(500):
        w = WrenchStamped()
        w.header.frame_id = rng.choice(NAMES)
        w.header.stamp = Time(sec=rng.randint(0, 2**31 - 1), nanosec=rng.randint(0, 10**9 - 1))
        values = [rng.choice([math.nan, math.inf, -0.0, rng.uniform(-50, 50)])
                  for _ in range(6)]
        w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = values[:3]
        w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = values[3:]
        stamp, back = cdr.read_wrench_stamped(serialize_message(w))
        assert stamp == w.header.stamp.sec + 1e-9 * w.header.stamp.nanosec
        assert same_floats(list(back), values)


def test_bytes_that_are_not_the_message_are_a_cdr_error():
    msg = JointState(name=['q1', 'q2'], position=[1.0, 2.0], velocity=[], effort=[3.0, 4.0])
    data = cdr.serialize(msg, serialize_message)
    for cut in range(len(data)):  # every truncation of a valid frame
        with pytest.raises(cdr.CdrError):
            cdr.read_joint_state(data[:cut])
    with pytest.raises(cdr.CdrError, match='not CDR_LE'):
        cdr.read_joint_state(b'\x00\x00\x00\x00' + data[4:])  # big-endian CDR
    wrench = cdr.serialize(WrenchStamped(), serialize_message)
    with pytest.raises(cdr.CdrError):
        cdr.read_wrench_stamped(wrench[:-1])
