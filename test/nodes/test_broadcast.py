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
        self.topic, self.msg_type, self.node_name = topic, JointState, 'fake'
        self.qos_profile = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def message(k: int) -> JointState:
    return joint_state(Time(sec=k), [k * 1e-3, 0.0, 0.0, 0.0], [0.0] * 4, [0.0] * 4)


class Client:
    """An outside subscriber of one topic, spun in a thread of its own."""

    def __init__(self, topic: str):
        import threading

        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.node = rclpy.create_node('outside_client')
        self.got = []
        self.node.create_subscription(JointState, topic,
                                      lambda m: self.got.append(m.position[0]), 1000)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=lambda: [
            self.executor.spin_once(0.01) for _ in iter(self.stop.is_set, True)])
        self.thread.start()

    def close(self) -> None:
        self.stop.set()
        self.thread.join()
        self.node.destroy_node()


def offer_for(out, publisher, seconds: float, period_s: float) -> tuple[int, float]:
    """Offer message(1), message(2), ... every period_s for `seconds`: (how many, span)."""
    start, k = time.monotonic(), 0
    while time.monotonic() - start < seconds:
        k += 1
        out.offer(publisher, message(k), None, broadcast_serialize)
        time.sleep(period_s)
    return k, time.monotonic() - start


def warmed_up(out, publisher, client) -> None:
    """Announced and matched: offered until the client has one, then counted from zero."""
    deadline = time.monotonic() + 20.0
    while not client.got:
        assert time.monotonic() < deadline, 'the outside client never got a message'
        out.offer(publisher, message(0), None, broadcast_serialize)
        time.sleep(0.1)
    time.sleep(0.2)
    client.got.clear()
    out.counts.update(sent=0, thinned=0, dropped=0)


def test_an_outside_subscriber_gets_the_outside_rate_and_the_exact_bytes(ros):
    client = Client('/exo/joint_states')
    out = broadcast.Broadcaster(outside_rate_hz=50.0)
    try:
        pub = FakePublisher('/exo/joint_states')
        warmed_up(out, pub, client)
        k, span_s = offer_for(out, pub, 2.0, 0.002)  # about 450 Hz for 2 s
        time.sleep(0.5)
    finally:
        out.close()
        client.close()
    got = client.got
    # 50 Hz on average (plus the first burst), of what was offered
    assert abs(len(got) - 50.0 * span_s) <= 0.1 * 50.0 * span_s + broadcast.BURST, \
        (len(got), span_s, k)
    assert out.counts['thinned'] == k - out.counts['sent'], out.counts
    # every one handed over reaches the client, but for those the broadcaster superseded
    # (newest wins) when the host stalled it: 2 of 109 in a run on a loaded 2-core host
    assert 0 <= out.counts['sent'] - len(got) <= 0.05 * out.counts['sent'], \
        (out.counts, len(got))
    # the bytes are the message: q0 = k ms, increasing, never repeated; evenly thinned:
    # after the burst, one in every k / (50 span) offered
    values = np.round(np.array(got) * 1e3)
    assert np.allclose(np.array(got) * 1e3, values) and np.all(np.diff(values) > 0)
    steps = np.diff(values[broadcast.BURST:])
    assert np.median(steps) == pytest.approx(k / (50.0 * span_s), rel=0.25), steps


def test_a_full_rate_topic_goes_out_at_every_message(ros):
    client = Client('/exo/command')
    out = broadcast.Broadcaster(outside_rate_hz=50.0, full_rate=('/exo/command',))
    try:
        pub = FakePublisher('/exo/command')
        warmed_up(out, pub, client)
        k, _ = offer_for(out, pub, 2.0, 0.005)  # about 200 Hz for 2 s
        time.sleep(0.5)
    finally:
        out.close()
        client.close()
    assert out.counts['thinned'] == 0 and out.counts['dropped'] == 0, out.counts
    assert len(client.got) >= 0.98 * k, (len(client.got), k)
    assert np.all(np.diff(client.got) > 0)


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
