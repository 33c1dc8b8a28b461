"""`exo-teleop record / play / report` on a mock session run as separate processes."""

import json
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from ros_helpers import (
    Graph,
    Recorder,
    free_port,
    judged_on_a_working_host,
    stop_process,
    wait_for,
    workload_now_s,
)
from sensor_msgs.msg import JointState

from exo_teleop.bag.reader import read_messages

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone

BIN = Path(sys.executable).parent
EXO = [sys.executable, '-m', 'exo_teleop.tools.cli']




@pytest.fixture(scope='module')
def session(tmp_path_factory):
    """5 s of mock_hardware + motor_driver recorded with `exo-teleop record --duration 5`."""
    bag = tmp_path_factory.mktemp('rec') / 'mock_session'
    port = free_port()
    ports = [free_port(socket.SOCK_DGRAM) for _ in range(2)]
    procs = [subprocess.Popen(
        [BIN / 'mock_hardware', '--ros-args', '-p', 'can_interface:=socketcand', '-p',
         f'socketcand_port:={port}', '-p', f'elbow.port:={ports[0]}', '-p',
         f'hand.port:={ports[1]}', '-p', 'scenario:=sinusoid', '-p', 'rate_hz:=500.0'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    time.sleep(1.5)
    procs.append(subprocess.Popen(
        [BIN / 'motor_driver', '--ros-args', '-p', 'can_interface:=socketcand', '-p',
         f'socketcand_port:={port}', '-p', 'rate_hz:=200.0'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    time.sleep(1.0)
    try:
        out = subprocess.run([*EXO, 'record', '--output', str(bag), '--duration', '5'],
                             capture_output=True, text=True, timeout=60)
    finally:
        for p in procs:
            stop_process(p)
    assert out.returncode == 0, out.stderr
    return bag


def test_session_bag_has_the_graph_and_an_independent_reader_agrees(session):
    messages = read_messages(session)
    topics = {m.topic for m in messages}
    assert {'/exo/joint_states', '/mock/truth/joint_states', '/mock/truth/friction',
            '/diagnostics'} <= topics
    truth = [m for m in messages if m.topic == '/mock/truth/joint_states']
    assert len(truth) >= 150  # 5 s, less the time discovery took for this topic
    span_s = (truth[-1].log_time_ns - truth[0].log_time_ns) * 1e-9
    # the mock's 100 Hz truth timer is never faster (slower where the host starves it: a
    # 2-core CI host gave 50 Hz, so how much slower is not a fact of the code)
    assert (len(truth) - 1) / span_s < 110.0
    from rosbags.highlevel import AnyReader
    with AnyReader([session]) as reader:
        counts = {}
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    mine = {}
    for m in messages:
        mine[m.topic] = mine.get(m.topic, 0) + 1
    assert counts == mine


def test_report_writes_figures_metrics_and_summary(session, tmp_path):
    out = subprocess.run([*EXO, 'report', str(session), '--out', str(tmp_path / 'r')],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    metrics = json.loads((tmp_path / 'r' / 'metrics.json').read_text())
    # the report's figures against the bag read here: rate over the topic's own span
    # (receive times), duration from the first message to the last of any topic
    messages = read_messages(session)
    states = [m.log_time_ns for m in messages if m.topic == '/exo/joint_states']
    rate_hz = (len(states) - 1) / ((states[-1] - states[0]) * 1e-9)
    assert metrics['joint_states_rate_hz'] == pytest.approx(rate_hz, rel=1e-6)
    assert rate_hz < 220.0  # the driver at 200 Hz is never faster
    duration_s = (max(m.log_time_ns for m in messages) - messages[0].log_time_ns) * 1e-9
    assert metrics['duration_s'] == pytest.approx(duration_s, rel=1e-6)
    assert 4.0 < duration_s < 6.0  # `record --duration 5`
    report = (tmp_path / 'r' / 'report.md').read_text()
    for png in ('joint_tracking.png', 'motor_torques.png', 'friction.png', 'loop_period.png'):
        assert f']({png})' in report
        assert (tmp_path / 'r' / png).stat().st_size > 5000


def test_play_republishes_with_the_original_timing(session, ros):
    recorded = [m for m in read_messages(session) if m.topic == '/exo/joint_states']
    probe = rclpy.create_node('play_probe')
    graph = Graph(probe)
    rec = Recorder(probe, JointState, '/exo/joint_states', depth=10000)
    try:
        workload_s = workload_now_s()
        t0 = time.monotonic()
        out = subprocess.run([*EXO, 'play', str(session), '--rate', '2', '--topics',
                              '/exo/joint_states'], capture_output=True, text=True, timeout=60)
        elapsed = time.monotonic() - t0
        assert out.returncode == 0, out.stderr
        assert wait_for(lambda: len(rec.messages) >= 0.99 * len(recorded), 5.0)
        span = (recorded[-1].log_time_ns - recorded[0].log_time_ns) * 1e-9
        assert span / 2 * 0.9 < elapsed, (elapsed, span)  # half speed, never faster

        def check():  # plus start-up: 5 s (a host 3 times slower took 7.6 s more than span / 2)
            assert elapsed < span / 2 + 5.0, (elapsed, span)
        judged_on_a_working_host(check, 'the play time', before_s=workload_s)
        assert [m.position[0] for m in rec.messages[:50]] == pytest.approx(
            [m.position[0] for m in _decode(recorded[:50])])
    finally:
        graph.close()


def _decode(messages):
    from rclpy.serialization import deserialize_message
    return [deserialize_message(m.data, JointState) for m in messages]


def test_truncated_bag_keeps_complete_chunks_and_corrupt_is_a_one_line_error(session,
                                                                              tmp_path):
    mcap_file = next(session.glob('*.mcap'))
    cut = tmp_path / 'cut'
    cut.mkdir()
    data = mcap_file.read_bytes()
    (cut / 'cut_0.mcap').write_bytes(data[:len(data) * 2 // 3])  # as if killed: no summary
    partial = read_messages(cut)
    assert 0 < len(partial) < len(read_messages(session))
    out = subprocess.run([*EXO, 'report', str(cut), '--out', str(tmp_path / 'r2')],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    bad = tmp_path / 'bad'
    bad.mkdir()
    (bad / 'bad_0.mcap').write_bytes(b'\x89MCAP0\r\n' + bytes(range(256)) * 4)
    for target in (bad, tmp_path / 'missing'):
        out = subprocess.run([*EXO, 'report', str(target), '--out', str(tmp_path / 'r3')],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 2
        assert out.stderr.count('\n') == 1 and 'Traceback' not in out.stderr


def test_record_refuses_an_unwritable_output(tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    out = subprocess.run([*EXO, 'record', '--output', str(blocker / 'bag'), '--duration', '1'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and 'output' in out.stderr and 'Traceback' not in out.stderr
    shutil.rmtree(tmp_path, ignore_errors=True)
