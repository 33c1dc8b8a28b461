"""mock_hardware, motor_driver and ft_sensor as separate processes (socketcand on 127.0.0.1)."""

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from ros_helpers import (
    Graph,
    Recorder,
    call,
    enable_motors,
    free_port,
    start_node,
    stop_process,
    wait_for,
)
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from exo_teleop.nodes.common import stamp_s

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone

BIN = Path(sys.executable).parent
TORQUE_QUANTUM = 130.0 / 4095








@pytest.fixture(scope='module')
def processes(ros):
    can_port, elbow, hand = free_port(), free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_DGRAM)
    # rates below the production 1 kHz: four Python processes share 2 cores with this test
    mock = start_node('mock_hardware', 'can_interface:=socketcand',
                      f'socketcand_port:={can_port}', f'elbow.port:={elbow}',
                      f'hand.port:={hand}', 'scenario:=sinusoid', 'rate_hz:=500.0',
                      'ft_rate_hz:=250.0')
    time.sleep(1.5)  # the socketcand server must listen before the driver connects
    # the emulated firmware shares a 2-core host with 100 ms stalls: allow 50 ms of silence
    driver = start_node('motor_driver', 'can_interface:=socketcand',
                        f'socketcand_port:={can_port}', 'silent_timeout_s:=0.2',
                        'rate_hz:=250.0', 'command_timeout_s:=0.1')
    ft = start_node('ft_sensor', f'elbow.port:={elbow}', f'hand.port:={hand}')
    probe = rclpy.create_node('xproc_probe')
    graph = Graph(probe)
    rec = {
        'states': Recorder(probe, JointState, '/exo/joint_states', 1000),
        # the newest 50 of the 100 Hz truth: its `last` is read, and a probe starved beside the
        # SCHED_FIFO mock fell 10 s behind a deep queue (test_node_graph)
        'truth': Recorder(probe, JointState, '/mock/truth/joint_states', 50),
        'hand': Recorder(probe, WrenchStamped, '/exo/ft/hand', 1000),
        'truth_hand': Recorder(probe, WrenchStamped, '/mock/truth/wrench/hand', 1000),
        'diagnostics': Recorder(probe, DiagnosticArray, '/diagnostics', 100),
    }
    yield probe, rec, {'mock': mock, 'driver': driver, 'ft': ft}
    graph.close()
    logs = {name: stop_process(p) for name, p in (('driver', driver), ('ft', ft), ('mock', mock))}
    for name, log in logs.items():
        assert 'Traceback' not in log, f'{name}:\n{log}'


def set_param(probe, node, name, value):
    msg = ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_INTEGER,
                                                       integer_value=value))
    request = SetParameters.Request(parameters=[msg])
    return call(probe, SetParameters, f'/{node}/set_parameters', request,
                timeout_s=15.0).results[0]


def test_states_and_wrenches_flow_across_processes(processes):
    probe, rec, procs = processes
    assert wait_for(lambda: len(rec['states'].messages) > 200 and len(rec['hand'].messages) > 100
                    and len(rec['truth'].messages) > 20, 20.0), {
        k: len(v.messages) for k, v in rec.items()}
    def closest(messages, t):
        return min(messages, key=lambda m: abs(stamp_s(m) - t))

    # each truth sample against the driver state / sensor reading closest in time (medians:
    # a 100 ms host stall in one process must not decide the test)
    q_err, f_err, f_ref = [], [], []
    for truth in rec['truth'].messages[-20:]:
        state = closest(rec['states'].messages, stamp_s(truth))
        dt = abs(stamp_s(state) - stamp_s(truth))
        if dt < 0.02:  # joints move below 1 rad/s here: allow 1 rad/s x dt
            q_err.append(np.abs(np.subtract(state.position, truth.position)).max() - dt)
    for truth in rec['truth_hand'].messages[-20:]:
        sensed = closest(rec['hand'].messages, stamp_s(truth))
        if abs(stamp_s(sensed) - stamp_s(truth)) < 0.005:
            # the sensor reads the truth force in its own frame: same magnitude
            norm = [np.linalg.norm([getattr(m.wrench.force, a) for a in 'xyz'])
                    for m in (sensed, truth)]
            f_err.append(abs(norm[0] - norm[1]))
            f_ref.append(norm[1])
    assert len(q_err) >= 3 and len(f_err) >= 3, (len(q_err), len(f_err))
    assert np.median(q_err) < 0.01
    assert np.median(f_err) < 0.5 + 0.1 * np.median(f_ref)
    # the 600-800 Hz topics are done with: stop them, or the probe's callbacks hold the GIL
    # and the next test's command publisher cannot keep the 20 ms watchdog fed
    rec['states'].close()
    rec['hand'].close()


def test_commanded_torque_is_applied_then_silent_motor_faults(processes):
    probe, rec, procs = processes
    assert enable_motors(probe).success
    pub = probe.create_publisher(JointState, '/exo/command', 10)
    assert wait_for(lambda: pub.get_subscription_count() > 0, 15.0)  # DDS discovery
    names = ['shoulder_1', 'shoulder_2', 'shoulder_3', 'elbow']

    def push(torques, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            pub.publish(JointState(name=names, effort=torques))
            time.sleep(0.005)

    target = [0.3, 0.9, -0.4, 0.2]
    end = time.monotonic() + 5.0
    while time.monotonic() < end and not np.allclose(rec['truth'].last.effort, target,
                                                    atol=TORQUE_QUANTUM):
        push(target, 0.1)
    diag = [(st.name, st.message) for st in rec['diagnostics'].last.status]
    np.testing.assert_allclose(rec['truth'].last.effort, target, atol=TORQUE_QUANTUM,
                               err_msg=str(diag))
    assert set_param(probe, 'mock_hardware', 'fault_silent_motor', 1).successful
    push([0.3, 0.9, -0.4, 0.2], 1.0)

    def others_at_zero():  # motor 1 cannot hear us; the truth reaches this process late when
        push([0.3, 0.9, -0.4, 0.2], 0.05)  # the host stalls it: up to 5 s more
        return np.all(np.abs(np.array(rec['truth'].last.effort)[1:]) <= TORQUE_QUANTUM)
    assert wait_for(others_at_zero, 5.0), rec['truth'].last.effort

    def error_reported():
        return any(s.level == DiagnosticStatus.ERROR and 'silent' in s.message
                   for m in rec['diagnostics'].messages for s in m.status)
    assert wait_for(error_reported, 3.0)
    assert set_param(probe, 'mock_hardware', 'fault_silent_motor', 0).successful
    call(probe, Trigger, '/motor_driver/disable', timeout_s=15.0)


def test_unknown_interface_is_refused_with_a_message(ros):
    out = subprocess.run([str(BIN / 'motor_driver'), '--ros-args', '-p',
                          'can_interface:=pcan'], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert 'can_interface' in out.stderr and 'Traceback' not in out.stderr


def test_environment_is_loopback_only():
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
