"""recorder: what it writes, read back with the mcap reader and with rosbags (independent)."""

import threading
import time

import pytest
import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from ros_helpers import Graph, call, wait_for
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from exo_teleop.bag.reader import read_messages
from exo_teleop.nodes.common import ParameterError
from exo_teleop.nodes.recorder import Recorder

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone

N_MESSAGES = 1000


def joint_state(k):
    msg = JointState(name=['shoulder_1', 'shoulder_2', 'shoulder_3', 'elbow'],
                     position=[0.001 * k, 0.3, -0.2, 0.6 + 1e-6 * k],
                     velocity=[0.1, 0.2, 0.3, 0.4], effort=[1.0, -1.0, 0.5, float(k)])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_000 + k // 1000, (k % 1000) * 1000
    return msg


def wrench(k):
    msg = WrenchStamped()
    msg.header.frame_id = 'hand_ft'
    msg.header.stamp.sec = 1_700_000_100
    msg.wrench.force.x, msg.wrench.torque.z = 0.5 * k, -0.25
    return msg


def canonical(data: bytes, cls) -> str:
    """The decoded message as text (CDR padding bytes are undefined)."""
    return repr(deserialize_message(data, cls))


@pytest.fixture(scope='module')
def recorded(ros, tmp_path_factory):
    """1000 JointState + 1000 WrenchStamped at ~500 Hz, recorded with zstd chunks."""
    out = tmp_path_factory.mktemp('bags') / 'session'
    source = rclpy.create_node('bag_source')
    pubs = (source.create_publisher(JointState, '/exo/joint_states', 1000),
            source.create_publisher(WrenchStamped, '/exo/ft/hand', 1000))
    recorder = Recorder(parameter_overrides=[Parameter('output', value=str(out)),
                                             Parameter('discovery_period_s', value=0.1)])
    graph = Graph(source, recorder)
    assert wait_for(lambda: len(recorder.received) == 2, 10.0), recorder.received
    time.sleep(0.5)  # the subscriptions match the publishers
    sent = {'/exo/joint_states': [], '/exo/ft/hand': []}
    for k in range(N_MESSAGES):
        for (topic, make), pub in zip((('/exo/joint_states', joint_state),
                                       ('/exo/ft/hand', wrench)), pubs, strict=True):
            msg = make(k)
            pub.publish(msg)
            sent[topic].append(serialize_message(msg))
        time.sleep(0.002)
    wait_for(lambda: sum(recorder.received.values()) >= 2 * N_MESSAGES, 5.0)
    assert call(source, Trigger, '/recorder/stop').success
    graph.close()
    return out, sent


def test_counts_and_bytes_round_trip_with_the_mcap_reader(recorded):
    out, sent = recorded
    messages = read_messages(out)
    for topic, expected in sent.items():
        got = [m.data for m in messages if m.topic == topic]
        assert len(got) >= 0.99 * len(expected)
        assert len(got[0]) == len(expected[0])
        # the same CDR content, nothing invented; compared decoded, since the CDR alignment
        # padding bytes are not initialised by the serializer (they differ run to run)
        cls = JointState if topic == '/exo/joint_states' else WrenchStamped
        assert {canonical(b, cls) for b in got} <= {canonical(b, cls) for b in expected}
    js = [m for m in messages if m.topic == '/exo/joint_states']
    assert js[0].type == 'sensor_msgs/msg/JointState'
    # publish time = header stamp, log time = receive time (now, not 2023)
    assert js[5].publish_time_ns == 1_700_000_000 * 10**9 + 5 * 1000
    assert js[5].log_time_ns > 1_750_000_000 * 10**9


def test_an_independent_reader_opens_the_bag_and_parses_the_schemas(recorded):
    from rosbags.highlevel import AnyReader
    out, sent = recorded
    with AnyReader([out]) as reader:
        topics = {c.topic: c for c in reader.connections}
        assert topics['/exo/joint_states'].msgtype == 'sensor_msgs/msg/JointState'
        assert topics['/exo/ft/hand'].msgtype == 'geometry_msgs/msg/WrenchStamped'
        positions, forces = [], []
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)  # uses the embedded schema
            if connection.topic == '/exo/joint_states':
                positions.append(msg.position[0])
            else:
                assert msg.header.frame_id == 'hand_ft'
                forces.append(msg.wrench.force.x)
    assert len(positions) >= 0.99 * N_MESSAGES and len(forces) >= 0.99 * N_MESSAGES
    assert positions == sorted(positions)  # receive order = publish order here
    assert set(forces) <= {0.5 * k for k in range(N_MESSAGES)}


def test_schema_text_is_rosbag2_style(recorded):
    from mcap.reader import make_reader
    out, _ = recorded
    with open(next(out.glob('*.mcap')), 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        schema = next(s for s in summary.schemas.values()
                      if s.name == 'sensor_msgs/msg/JointState')
        text = schema.data.decode()
        assert schema.encoding == 'ros2msg'
        assert '\n' + '=' * 80 + '\nMSG: std_msgs/Header\n' in text
        assert '\nMSG: builtin_interfaces/Time\n' in text
        channel = next(c for c in summary.channels.values() if c.topic == '/exo/joint_states')
        assert channel.message_encoding == 'cdr'
        assert 'reliability: reliable' in channel.metadata['offered_qos_profiles']
        assert 'rosbag2' in {m.name for m in reader.iter_metadata()}


def test_metadata_yaml_is_rosbag2_version_9(recorded):
    import yaml
    out, sent = recorded
    info = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts['/exo/joint_states'] >= 0.99 * N_MESSAGES
    assert info['message_count'] == sum(counts.values())
    qos = info['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles']
    assert isinstance(qos, list) and set(qos[0]) == {
        'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
        'liveliness_lease_duration', 'avoid_ros_namespace_conventions'}
    assert all((out / p).is_file() for p in info['relative_file_paths'])


def test_unwritable_output_is_refused_at_start(ros, tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    with pytest.raises(ParameterError, match='output'):
        Recorder(parameter_overrides=[Parameter('output', value=str(blocker / 'bag'))])


def test_a_dead_bag_writer_stops_the_recording_with_an_error_and_a_count(ros, tmp_path):
    """The writer process killed under the recorder: no exception reaches the callbacks,
    every message from then on is counted as lost, and close() still returns."""
    import os
    import signal
    source = rclpy.create_node('bag_source_dead_writer')
    pub = source.create_publisher(JointState, '/exo/joint_states', 1000)
    recorder = Recorder(parameter_overrides=[Parameter('output', value=str(tmp_path / 'b')),
                                             Parameter('discovery_period_s', value=0.1)])
    graph = Graph(source, recorder)
    try:
        assert wait_for(lambda: '/exo/joint_states' in recorder.received, 10.0)
        time.sleep(0.5)
        os.kill(recorder.bag.pid, signal.SIGKILL)
        for k in range(300):
            pub.publish(joint_state(k))
            time.sleep(0.002)
        assert wait_for(lambda: recorder.bag is None, 5.0)  # the writer thread saw EPIPE
        received = recorder.received['/exo/joint_states']
        assert received > 0 and recorder.lost > 0
        assert recorder.lost <= received  # lost ones were received ones (none invented)
        recorder.close()
    finally:
        graph.close()


def big_joint_state(k: int, floats: int) -> JointState:
    """A joint state of `floats` positions (8 bytes each), the first one k."""
    return JointState(position=[float(k)] + [0.5] * (floats - 1))


def test_a_stalled_bag_writer_costs_the_bag_messages_not_the_recorders_memory(ros, tmp_path):
    """The writer process frozen (SIGSTOP): the recorder holds at most max_queue_bytes for
    it, beyond the pipe's 1 MiB; later messages are dropped and counted as lost. Thawed, the
    bag holds the first ones, in order, and takes new ones again."""
    import os
    import signal
    floats, bound_bytes, pipe_bytes = 1250, 1024 * 1024, 1024 * 1024  # 10 kB messages
    message_bytes = len(serialize_message(big_joint_state(0, floats)))
    source = rclpy.create_node('bag_source_stalled_writer')
    pub = source.create_publisher(JointState, '/exo/joint_states', 1000)
    recorder = Recorder(parameter_overrides=[Parameter('output', value=str(tmp_path / 'b')),
                                             Parameter('discovery_period_s', value=0.1),
                                             Parameter('max_queue_bytes', value=bound_bytes)])
    graph = Graph(source, recorder)
    try:
        assert wait_for(lambda: '/exo/joint_states' in recorder.received, 10.0)
        time.sleep(0.5)
        os.kill(recorder.bag.pid, signal.SIGSTOP)
        for k in range(600):  # 6 MB: three times the bound and the pipe
            pub.publish(big_joint_state(k, floats))
            time.sleep(0.001)
        assert wait_for(lambda: recorder.received['/exo/joint_states'] == 600, 10.0)
        lost_frozen = recorder.lost
        assert recorder.queued_bytes <= bound_bytes
        kept = 600 - lost_frozen
        assert lost_frozen > 0 and kept * message_bytes <= bound_bytes + pipe_bytes + message_bytes
        os.kill(recorder.bag.pid, signal.SIGCONT)
        assert wait_for(lambda: recorder.queued_bytes == 0, 10.0)
        for k in range(600, 650):  # taken again once it caught up
            pub.publish(big_joint_state(k, floats))
            time.sleep(0.002)
        assert wait_for(lambda: recorder.received['/exo/joint_states'] == 650, 10.0)
        recorder.close()
    finally:
        if recorder.bag is not None:
            os.kill(recorder.bag.pid, signal.SIGCONT)  # a failed assert must not hang close()
        graph.close()
    firsts = [deserialize_message(m.data, JointState).position[0]
              for m in read_messages(tmp_path / 'b', topics=['/exo/joint_states'])]
    assert firsts == [float(k) for k in [*range(kept), *range(600, 650)]]
    assert recorder.lost == lost_frozen == recorder.dropped


def test_closing_on_a_writer_process_that_takes_nothing_kills_it_and_returns(ros, tmp_path,
                                                                             monkeypatch):
    """The writer process frozen while the pipe is full: close() waits WRITER_TIMEOUT_S for
    the writer thread, then kills the process and returns; what it did not take is lost."""
    import os
    import signal

    from exo_teleop.nodes import recorder as recorder_module
    monkeypatch.setattr(recorder_module, 'WRITER_TIMEOUT_S', 2.0)
    source = rclpy.create_node('bag_source_frozen_writer')
    pub = source.create_publisher(JointState, '/exo/joint_states', 1000)
    recorder = Recorder(parameter_overrides=[Parameter('output', value=str(tmp_path / 'b')),
                                             Parameter('discovery_period_s', value=0.1)])
    graph = Graph(source, recorder)
    pid = recorder.bag.pid
    try:
        assert wait_for(lambda: '/exo/joint_states' in recorder.received, 10.0)
        time.sleep(0.5)
        os.kill(pid, signal.SIGSTOP)
        for k in range(300):  # 3 MB: the pipe (1 MiB) full, the writer thread blocked
            pub.publish(big_joint_state(k, 1250))
            time.sleep(0.001)
        assert wait_for(lambda: recorder.received['/exo/joint_states'] == 300, 10.0)
        start = time.monotonic()
        closer = threading.Thread(target=recorder.close)
        closer.start()
        closer.join(timeout=20.0)
        closed_s = time.monotonic() - start if not closer.is_alive() else float('inf')
    finally:
        try:
            os.kill(pid, signal.SIGCONT)  # if still there, it must not hang the test
        except ProcessLookupError:
            pass
        graph.close()
    assert 2.0 <= closed_s < 20.0, closed_s  # inf: close() still waiting
    assert recorder.bag is None and 0 < recorder.lost < 300, recorder.lost
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)  # killed and reaped
