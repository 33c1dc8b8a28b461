"""In-process delivery (nodes/intra.py): the observer, admittance and controller composed with
a stand-in driver, in this process, as the loop topology composes them.

Expected torques come from the test's own model (reference_model.gravity_torque) and the
messages the chain published in the same cycle; "nothing serialized" is the hub's count of
DDS publishes, checked against an outside subscriber that does receive every message.
"""

import threading
import time

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from reference_model import gravity_torque
from sensor_msgs.msg import JointState

from exo_teleop.nodes.admittance import AdmittanceNode
from exo_teleop.nodes.common import joint_state
from exo_teleop.nodes.controller import ControllerNode
from exo_teleop.nodes.intra import IntraProcess, TopicNode
from exo_teleop.nodes.momentum_observer import MomentumObserverNode

REALTIME = pytest.mark.realtime  # judged in real time: `make test` runs these alone

CHAIN = ('/exo/joint_states', '/exo/ft/elbow', '/exo/ft/hand', '/exo/external_torque',
         '/exo/observer/disturbance', '/exo/observer/friction', '/exo/reference',
         '/exo/command')
KP, KD = 50.0, 20.0


class StandInDriver(TopicNode):
    """Publishes what motor_driver and ft_sensor would, on demand."""

    def __init__(self):
        super().__init__('stand_in_driver')
        self.state_pub = self.create_publisher(JointState, '/exo/joint_states', 10)
        self.wrench_pub = {name: self.create_publisher(WrenchStamped, f'/exo/ft/{name}', 10)
                           for name in ('elbow', 'hand')}

    def cycle(self, k: int) -> Time:
        """Wrenches, then the joint state of cycle k (as the loop's read stages do)."""
        stamp = Time(sec=2000, nanosec=1_000_000 * k)
        for i, (name, pub) in enumerate(self.wrench_pub.items()):
            msg = WrenchStamped()
            msg.header.stamp, msg.header.frame_id = stamp, f'{name}_ft'
            msg.wrench.force.x = 2.0 + 0.1 * k + i
            msg.wrench.force.z = -1.0 + 0.05 * k
            pub.publish(msg)
        q = np.array([0.05, 0.35, -0.1, 0.7]) + 0.001 * k
        qd = np.array([0.1, -0.05, 0.02, 0.2])
        tau = np.array([1.0, 2.0, -0.5, 0.3])
        self.state_pub.publish(joint_state(stamp, q, qd, tau))
        return stamp


class Probe(TopicNode):
    """Composed last: keeps every message of the chain's outputs, in arrival order."""

    def __init__(self):
        super().__init__('intra_probe')
        self.seen = {topic: [] for topic in CHAIN}
        for topic in CHAIN:
            kind = WrenchStamped if '/ft/' in topic else JointState
            self.create_subscription(kind, topic, self.seen[topic].append, 10)


@pytest.fixture
def composed(ros):
    hub = IntraProcess().__enter__()
    nodes = []
    try:
        nodes.append(StandInDriver())
        nodes.append(MomentumObserverNode())
        nodes.append(AdmittanceNode())
        nodes.append(ControllerNode(parameter_overrides=[
            Parameter('mode', value='pd_mo'), Parameter('blend_s', value=0.0),
            Parameter('kp_nm_rad', value=[KP] * 4), Parameter('kd_nm_s_rad', value=[KD] * 4)]))
        nodes.append(Probe())
        hub.finalize()
        yield hub, nodes[0], nodes[-1]
    finally:
        for node in reversed(nodes):
            node.close() if hasattr(node, 'close') else None
            node.destroy_node()
        hub.__exit__(None, None, None)


def stamp_of(msg) -> tuple:
    return msg.header.stamp.sec, msg.header.stamp.nanosec


@REALTIME
def test_one_joint_state_carries_the_whole_chain_within_its_cycle(composed):
    hub, driver, probe = composed
    for k in range(1, 8):
        before = {topic: len(msgs) for topic, msgs in probe.seen.items()}
        stamp = driver.cycle(k)
        # every output of the chain was produced before publish() returned
        new = {topic: probe.seen[topic][before[topic]:] for topic in CHAIN}
        if k < 3:
            continue  # the admittance enables at its first joint state (no reference yet)
        for topic in CHAIN:
            assert len(new[topic]) == 1, (k, topic, len(new[topic]))
            assert stamp_of(new[topic][0]) == (stamp.sec, stamp.nanosec), (k, topic)
        state, ref = new['/exo/joint_states'][0], new['/exo/reference'][0]
        friction, command = new['/exo/observer/friction'][0], new['/exo/command'][0]
        q, qd = np.array(state.position), np.array(state.velocity)
        # pd_mo's feed-forward: all of it above 0.01 rad/s of the reference, less below
        share = np.minimum(1.0, np.abs(np.array(ref.velocity)) / 0.01)
        expected = (KP * (np.array(ref.position) - q) + KD * (np.array(ref.velocity) - qd)
                    + gravity_torque(q) + share * np.array(friction.effort))
        assert np.allclose(command.effort, expected, atol=1e-6), (k, command.effort, expected)
        assert np.abs(np.array(friction.effort)).max() > 0.1  # the feed-forward is in it
    assert hub.errors == 0
    # nobody outside: the chain's topics were never serialized nor taken from DDS
    counts = hub.counts()
    for topic in CHAIN:
        assert counts[topic][0] >= 6 and counts[topic][1] == 0, (topic, counts[topic])
    assert not set(CHAIN) & set(hub.dds_topics()), hub.dds_topics()


@REALTIME
def test_an_outside_subscriber_receives_every_message_of_every_topic(composed):
    hub, driver, probe = composed
    context = rclpy.Context()
    rclpy.init(context=context)
    outside = rclpy.create_node('outside_probe', context=context)
    received = {topic: [] for topic in CHAIN}
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    for topic in CHAIN:
        kind = WrenchStamped if '/ft/' in topic else JointState
        outside.create_subscription(kind, topic, received[topic].append, qos)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(outside)
    stop = threading.Event()
    thread = threading.Thread(target=lambda: [executor.spin_once(timeout_sec=0.05)
                                              for _ in iter(stop.is_set, True)], daemon=True)
    thread.start()
    try:
        publishers = [p for topic in CHAIN for p in hub.publishers_of(topic)]
        deadline = time.monotonic() + 20.0
        while any(p._publisher.get_subscription_count() == 0 for p in publishers):
            assert time.monotonic() < deadline, 'outside subscriber never matched'
            time.sleep(0.05)
        # matched on the publisher's side is not yet matched on the reader's: warm up until
        # every topic has arrived outside, then count from there
        k = 0
        while any(not received[t] for t in CHAIN):
            assert time.monotonic() < deadline, {t: len(v) for t, v in received.items()}
            k += 1
            driver.cycle(k)
            time.sleep(0.01)
        time.sleep(0.5)
        first = {topic: len(probe.seen[topic]) for topic in CHAIN}
        first_out = {topic: len(received[topic]) for topic in CHAIN}
        serialized0 = {topic: hub.counts()[topic][1] for topic in CHAIN}
        for cycle in range(k + 1, k + 41):
            driver.cycle(cycle)
            time.sleep(0.002)
        inside = {topic: probe.seen[topic][first[topic]:] for topic in CHAIN}
        deadline = time.monotonic() + 20.0
        while any(len(received[t]) - first_out[t] < len(inside[t]) for t in CHAIN) and \
                time.monotonic() < deadline:
            time.sleep(0.05)
        for topic in CHAIN:
            assert len(inside[topic]) == 40, (topic, len(inside[topic]))
            assert [stamp_of(m) for m in received[topic][first_out[topic]:]] == \
                [stamp_of(m) for m in inside[topic]], topic
        counts = hub.counts()
        for topic in CHAIN:  # each one serialized once, for the outside subscriber
            assert counts[topic][1] - serialized0[topic] == 40, (topic, counts[topic])
    finally:
        stop.set()
        thread.join(timeout=2.0)
        outside.destroy_node()
        rclpy.shutdown(context=context)


@REALTIME
def test_a_from_dds_subscription_gets_every_publisher_once_inside_and_outside(ros):
    """/diagnostics as the recorder takes it composed: the loop's own status (published in
    this process) and another process's (the mock's) each arrive once, none by hand-off."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    hub = IntraProcess().__enter__()
    inside = TopicNode('inside_publisher')
    recorder = TopicNode('from_dds_recorder')
    got = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    recorder.create_subscription(DiagnosticArray, '/diagnostics', got.append, qos, raw=True,
                                 from_dds=True)
    hand_off = []  # a plain composed subscription beside it still gets the hand-off
    recorder.create_subscription(DiagnosticArray, '/diagnostics', hand_off.append, qos)
    pub_inside = inside.create_publisher(DiagnosticArray, '/diagnostics', qos)
    hub.finalize()
    context = rclpy.Context()
    rclpy.init(context=context)
    outside = rclpy.create_node('outside_publisher', context=context)
    pub_outside = outside.create_publisher(DiagnosticArray, '/diagnostics', qos)
    executor = SingleThreadedExecutor()
    executor.add_node(recorder)
    stop = threading.Event()
    thread = threading.Thread(target=lambda: [executor.spin_once(timeout_sec=0.05)
                                              for _ in iter(stop.is_set, True)], daemon=True)
    thread.start()

    def status(source: str, k: int) -> DiagnosticArray:
        return DiagnosticArray(status=[DiagnosticStatus(name=source, hardware_id=str(k))])
    try:
        deadline = time.monotonic() + 20.0
        while pub_outside.get_subscription_count() == 0 or \
                pub_inside.get_subscription_count() < 2:  # the DDS reader + the hand-off
            assert time.monotonic() < deadline, 'never matched'
            time.sleep(0.05)
        time.sleep(0.5)  # matched on the writer's side first: let the reader's side follow
        for k in range(20):
            pub_inside.publish(status('inside', k))
            pub_outside.publish(status('outside', k))
            time.sleep(0.01)
        while len(got) < 40 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)  # a duplicate would arrive by now
        from rclpy.serialization import deserialize_message
        seen = [deserialize_message(data, DiagnosticArray).status[0] for data in got]
        for source in ('inside', 'outside'):
            ids = [int(s.hardware_id) for s in seen if s.name == source]
            assert ids == list(range(20)), (source, ids)
        assert [m.status[0].hardware_id for m in hand_off] == [str(k) for k in range(20)]
    finally:
        stop.set()
        thread.join(timeout=2.0)
        outside.destroy_node()
        rclpy.shutdown(context=context)
        recorder.destroy_node()
        inside.destroy_node()
        hub.__exit__(None, None, None)


def test_now_follows_use_sim_time_as_rclpy_clock_does(ros):
    """now_ns reads a cached use_sim_time: it must switch with the parameter, both ways, and
    agree with the node's own ROS clock (system time, then /clock time: 0 before any)."""
    node = TopicNode('clock_probe')
    try:
        before = time.time_ns()
        now = node.now_ns()
        assert before <= now <= time.time_ns()
        assert abs(node.get_clock().now().nanoseconds - now) < 50_000_000
        node.set_parameters([Parameter('use_sim_time', value=True)])
        assert node.get_clock().ros_time_is_active
        assert node.now_ns() == node.get_clock().now().nanoseconds == 0
        stamp = node.stamp_now()
        assert (stamp.sec, stamp.nanosec) == (0, 0)
        node.set_parameters([Parameter('use_sim_time', value=False)])
        assert not node.get_clock().ros_time_is_active
        stamp, wall_ns = node.stamp_now(), time.time_ns()
        assert abs(stamp.sec * 1_000_000_000 + stamp.nanosec - wall_ns) < 50_000_000
        assert 0 <= stamp.nanosec < 1_000_000_000
    finally:
        node.destroy_node()


def test_cdr_bytes_published_reach_raw_and_typed_subscribers_alike(ros):
    """A publisher may hand over the CDR bytes itself (the mock's truth does): a raw
    subscriber gets those exact bytes, a typed one the message they decode to, with rclpy's
    own serializer as the reference."""
    from rclpy.serialization import serialize_message
    hub = IntraProcess().__enter__()
    try:
        publisher_node, listener = TopicNode('bytes_publisher'), TopicNode('bytes_listener')
        raw, typed = [], []
        listener.create_subscription(JointState, '/mock/truth/joint_states', raw.append, 10,
                                     raw=True)
        listener.create_subscription(JointState, '/mock/truth/joint_states', typed.append, 10)
        pub = publisher_node.create_publisher(JointState, '/mock/truth/joint_states', 10)
        hub.finalize()
        msg = joint_state(Time(sec=7, nanosec=11), [0.1, 0.2, 0.3, 0.4], [1.0] * 4, [-2.0] * 4)
        data = serialize_message(msg)
        pub.publish(data)
        assert raw == [data]
        assert len(typed) == 1 and list(typed[0].position) == [0.1, 0.2, 0.3, 0.4]
        assert typed[0].header.stamp.nanosec == 11 and list(typed[0].effort) == [-2.0] * 4
    finally:
        listener.destroy_node()
        publisher_node.destroy_node()
        hub.__exit__(None, None, None)
