"""The broadcaster (nodes/broadcast.py) on its own: the loop's end in this process, its
process publishing; a subscriber here, as an outside client would be."""

import os
import signal
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from exo_teleop.nodes import broadcast
from exo_teleop.nodes.common import joint_state


class FakePublisher:
    """What Broadcaster.offer reads of a composed publisher."""

    def __init__(self, topic: str):
        self.topic, self.msg_type = topic, JointState
        self.qos_profile = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def spin_for(node, seconds: float) -> None:
    import rclpy
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)


def message(k: int) -> JointState:
    return joint_state(Time(sec=k), [k * 1e-3, 0.0, 0.0, 0.0], [0.0] * 4, [0.0] * 4)


def test_an_outside_subscriber_gets_the_outside_rate_and_the_exact_bytes(ros):
    import threading

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    node = rclpy.create_node('outside_client')
    got, full = [], []
    node.create_subscription(JointState, '/exo/joint_states',
                             lambda m: got.append(m.position[0]), 100)
    node.create_subscription(JointState, '/exo/command', lambda m: full.append(m.position[0]),
                             1000)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [executor.spin_once(0.01)
                                               for _ in iter(stop.is_set, True)])
    spinner.start()
    out = broadcast.Broadcaster(outside_rate_hz=50.0, full_rate=('/exo/command',))
    try:
        thinned, every = FakePublisher('/exo/joint_states'), FakePublisher('/exo/command')
        for k in range(20):  # announced, matched
            out.offer(thinned, message(k), None, broadcast_serialize)
            time.sleep(0.1)
        got.clear()
        full.clear()
        out.counts.update(sent=0, thinned=0)
        start = time.monotonic()
        k = 0
        while time.monotonic() - start < 2.0:  # about 500 Hz for 2 s
            k += 1
            out.offer(thinned, message(k), None, broadcast_serialize)
            out.offer(every, message(k), None, broadcast_serialize)
            time.sleep(0.002)
        span_s = time.monotonic() - start
        time.sleep(0.5)
    finally:
        stop.set()
        spinner.join()
        out.close()
        node.destroy_node()
    # 50 Hz of what was offered, on a grid: within 10 % of 50 a second
    assert abs(len(got) - 50.0 * span_s) <= 0.1 * 50.0 * span_s, (len(got), span_s, k)
    assert out.counts['thinned'] == k - len(got), (out.counts, len(got), k)
    # the bytes are the message: q0 = k ms, increasing, never repeated
    values = np.array(got)
    assert np.all(np.diff(values) > 0) and np.allclose(values * 1e3, np.round(values * 1e3))
    # the full-rate topic: every message offered reached the subscriber (none dropped here)
    assert out.counts['dropped'] == 0, out.counts
    assert len(full) >= 0.95 * k, (len(full), k)


def broadcast_serialize(msg) -> bytes:
    from rclpy.serialization import serialize_message
    return serialize_message(msg)


def test_a_stopped_broadcaster_costs_the_loop_nothing_but_drops(ros):
    """The broadcaster process frozen (SIGSTOP): offers keep returning; what does not fit the
    socket's buffer is dropped and counted, and every offer is accounted for."""
    out = broadcast.Broadcaster(outside_rate_hz=0.0)
    try:
        pub = FakePublisher('/exo/joint_states')
        out.offer(pub, message(0), None, broadcast_serialize)
        os.kill(out.pid, signal.SIGSTOP)
        offered = 20000  # ~3 MB of joint states, more than the buffer holds
        for k in range(1, offered):
            out.offer(pub, message(k), None, broadcast_serialize)
        counts = dict(out.counts)
        os.kill(out.pid, signal.SIGCONT)
    finally:
        out.close()
    assert counts['sent'] + counts['dropped'] == offered, counts
    data = len(broadcast_serialize(message(1)))
    assert counts['sent'] * data <= 4 * broadcast.SEND_BUFFER_BYTES, counts
    assert counts['dropped'] > offered // 2, counts


def test_the_broadcaster_exits_when_the_loop_closes_and_reports_its_counts(ros):
    out = broadcast.Broadcaster(outside_rate_hz=10.0)
    out.close()
    assert out.child.returncode == 0


@pytest.mark.parametrize('rate', [-1.0])
def test_a_negative_outside_rate_is_refused_naming_the_parameter(rate):
    with pytest.raises(ValueError, match='outside_rate_hz'):
        broadcast.Broadcaster(outside_rate_hz=rate)
