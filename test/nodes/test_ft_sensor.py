"""ft_sensor against the emulated RDT sensor (UDP on 127.0.0.1): values, bias, faults."""

import threading
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rclpy.parameter import Parameter
from ros_helpers import Graph, Recorder, call, wait_for
from std_srvs.srv import Trigger

from exo_teleop.mock.rdt_sensor import RdtSensorServer
from exo_teleop.nodes.common import ParameterError
from exo_teleop.nodes.ft_sensor import FtSensor

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone


class Source:
    """A settable wrench for the emulated sensor."""

    def __init__(self, wrench):
        self.wrench = tuple(wrench)
        self.lock = threading.Lock()

    def __call__(self):
        with self.lock:
            return self.wrench


@pytest.fixture
def rig(ros):
    source = Source((1.5, -2.25, 10.0, 0.125, -0.5, 0.0))
    server = RdtSensorServer('hand', 0, source, rate_hz=500.0, counts_per_force=1e6,
                             counts_per_torque=5e5)
    node = FtSensor(parameter_overrides=[
        Parameter('sensors', value=['hand']), Parameter('hand.port', value=server.port),
        Parameter('hand.counts_per_torque', value=5e5), Parameter('stale_timeout_s', value=0.05)])
    probe = rclpy.create_node('ft_probe')
    graph = Graph(node, probe)
    rig = type('Rig', (), {})()
    rig.source, rig.server, rig.node, rig.probe = source, server, node, probe
    rig.wrenches = Recorder(probe, WrenchStamped, '/exo/ft/hand', depth=1000)
    rig.diagnostics = Recorder(probe, DiagnosticArray, '/diagnostics')
    yield rig
    graph.close()
    server.close()


def values(msg):
    f, t = msg.wrench.force, msg.wrench.torque
    return (f.x, f.y, f.z, t.x, t.y, t.z)


def diag_level(rig):
    for msg in reversed(rig.diagnostics.messages):
        for status in msg.status:
            if status.name == 'ft_sensor: hand':
                return status
    return None


def test_wrench_is_counts_over_counts_per_unit(rig):
    assert wait_for(lambda: len(rig.wrenches.messages) > 50)
    msg = rig.wrenches.last
    assert msg.header.frame_id == 'hand_ft'
    # counts: round(1.5e6) / 1e6 ... torque 0.125 * 5e5 = 62500 counts / 5e5
    assert values(msg) == pytest.approx((1.5, -2.25, 10.0, 0.125, -0.5, 0.0), abs=1e-6)
    assert rig.node.rdt_clients['hand'].lost == 0


def test_bias_service_tares_the_reading(rig):
    assert wait_for(lambda: len(rig.wrenches.messages) > 10)
    assert call(rig.probe, Trigger, '/ft_sensor/bias').success
    time.sleep(0.1)
    with rig.source.lock:
        rig.source.wrench = (2.5, -2.25, 9.0, 0.125, -0.5, 1.0)
    time.sleep(0.1)
    assert values(rig.wrenches.last) == pytest.approx((1.0, 0.0, -1.0, 0.0, 0.0, 1.0), abs=1e-6)


def test_garbage_and_out_of_order_packets_are_counted_and_ignored(rig):
    rig.server.garbage = True
    client = rig.node.rdt_clients['hand']
    assert wait_for(lambda: client.malformed >= 3 and client.out_of_order >= 3, 3.0)
    n = len(rig.wrenches.messages)
    assert wait_for(lambda: len(rig.wrenches.messages) > n + 50, 2.0)  # still streaming
    assert values(rig.wrenches.last) == pytest.approx(rig.source.wrench, abs=1e-6)


def test_stall_gives_stale_diagnostics_and_recovers(rig):
    assert wait_for(lambda: len(rig.wrenches.messages) > 10)
    rig.server.stall = True
    assert wait_for(lambda: (s := diag_level(rig)) is not None and 'stale' in s.message, 3.0)
    assert diag_level(rig).level == DiagnosticStatus.ERROR
    rig.server.stall = False
    assert wait_for(lambda: diag_level(rig).level == DiagnosticStatus.OK, 3.0)


def test_saturation_is_reported(rig):
    rig.server.saturate = True
    assert wait_for(lambda: (s := diag_level(rig)) is not None and s.message == 'saturation', 3.0)
    assert diag_level(rig).level == DiagnosticStatus.ERROR


def test_lost_packets_are_counted(rig):
    """Skip 5 sequence numbers on the sensor side: the client counts 5 lost."""
    assert wait_for(lambda: len(rig.wrenches.messages) > 10)
    rig.server.skip_sequence(5)
    assert wait_for(lambda: rig.node.rdt_clients['hand'].lost == 5, 2.0)


@pytest.mark.parametrize('overrides,name', [
    ([Parameter('hand.counts_per_force', value=0.0)], 'hand.counts_per_force'),
    ([Parameter('stale_timeout_s', value=-1.0)], 'stale_timeout_s'),
    ([Parameter('sensors', value=['a', 'a'])], 'sensors'),
])
def test_bad_parameters_refused(ros, overrides, name):
    base = [Parameter('sensors', value=['hand'])]
    with pytest.raises(ParameterError, match=name):
        FtSensor(parameter_overrides=base + overrides)


def test_bias_on_start_and_lowpass(ros):
    """bias_on_start tares the first record; a 5 Hz low-pass reaches 1 - 1/e of a step after
    1 / (2 pi 5) = 32 ms (RDT at 1 kHz), hand-computed."""
    source = Source((3.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    server = RdtSensorServer('hand', 0, source, rate_hz=1000.0)
    node = FtSensor(parameter_overrides=[
        Parameter('sensors', value=['hand']), Parameter('hand.port', value=server.port),
        Parameter('bias_on_start', value=True), Parameter('lowpass_hz', value=5.0)])
    probe = rclpy.create_node('ft_probe2')
    graph = Graph(node, probe)
    rec = Recorder(probe, WrenchStamped, '/exo/ft/hand', depth=5000)
    try:
        assert wait_for(lambda: len(rec.messages) > 100)
        assert abs(values(rec.last)[0]) < 1e-9  # tared to the start-up reading
        n0 = len(rec.messages)
        with source.lock:
            source.wrench = (4.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # a 1 N step
        assert wait_for(lambda: len(rec.messages) > n0 + 300, 3.0)
        step = [values(m)[0] for m in rec.messages[n0:]]
        first = next(i for i, v in enumerate(step) if v > 1e-6)
        # 32 samples after the step: 1 - exp(-1) of 1 N, within the per-record discretisation
        assert step[first + 31] == pytest.approx(1 - np.exp(-1), abs=0.03)
        assert step[-1] == pytest.approx(1.0, abs=0.01)
    finally:
        graph.close()
        server.close()


def test_a_reader_behind_its_stream_publishes_the_newest_record_not_the_backlog():
    """50 records queued before the reader looks (a stalled host): it delivers record 50,
    the 49 older ones counted as superseded, none lost (hand-made RDT packets)."""
    import socket

    from exo_teleop.devices import rdt
    from exo_teleop.devices.datagram import open_endpoint
    from exo_teleop.nodes.ft_sensor import RdtClient
    delivered = []
    with open_endpoint('udp', ('127.0.0.1', 0)) as endpoint, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sensor:
        sensor.bind(('127.0.0.1', 0))
        address = endpoint.sock.getsockname()
        for seq in range(1, 51):  # Fx = seq N at 1e6 counts per newton
            sensor.sendto(rdt.encode_record(seq, seq, 0, (seq * 1_000_000, 0, 0, 0, 0, 0)),
                          address)
        client = RdtClient('hand', endpoint, sensor.getsockname(), 1e6, 1e6,
                           lambda values, status: delivered.append(values[0]),
                           stale_timeout_s=0.05)
        client.start_thread()
        try:
            assert wait_for(lambda: delivered, 2.0)
            time.sleep(0.1)  # nothing else is queued: nothing else comes
        finally:
            client.close()
    assert delivered == [50.0]
    assert (client.received, client.superseded, client.lost) == (50, 49, 0)
