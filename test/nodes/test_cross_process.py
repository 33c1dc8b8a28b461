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
from ros_helpers import Graph, Recorder, call, free_port, stop_process, wait_for
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

BIN = Path(sys.executable).parent
TORQUE_QUANTUM = 130.0 / 4095



CONFIG = Path(__file__).resolve().parents[2] / 'config'


def start(exe, *params):
    """Start an executable with its config/<exe>.yaml parameter file plus overrides."""
    args = [str(BIN / exe), '--ros-args', '--params-file', str(CONFIG / f'{exe}.yaml')]
    for p in params:
        args += ['-p', p]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)



@pytest.fixture(scope='module')
def processes(ros):
    can_port, elbow, hand = free_port(), free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_DGRAM)
    mock = start('mock_hardware', 'can_interface:=socketcand', f'socketcand_port:={can_port}',
                 f'elbow.port:={elbow}', f'hand.port:={hand}', 'scenario:=sinusoid')
    time.sleep(1.5)  # the socketcand server must listen before the driver connects
    # the emulated firmware shares a 2-core VM with 100 ms stalls: allow 50 ms of silence
    driver = start('motor_driver', 'can_interface:=socketcand', f'socketcand_port:={can_port}',
                   'silent_cycles_fault:=50')
    ft = start('ft_sensor', f'elbow.port:={elbow}', f'hand.port:={hand}')
    probe = rclpy.create_node('xproc_probe')
    graph = Graph(probe)
    rec = {
        'states': Recorder(probe, JointState, '/exo/joint_states', 1000),
        'truth': Recorder(probe, JointState, '/mock/truth/joint_states', 1000),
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
    return call(probe, SetParameters, f'/{node}/set_parameters', request).results[0]


def test_states_and_wrenches_flow_across_processes(processes):
    probe, rec, procs = processes
    assert wait_for(lambda: len(rec['states'].messages) > 200 and len(rec['hand'].messages) > 200
                    and len(rec['truth'].messages) > 20, 20.0), {
        k: len(v.messages) for k, v in rec.items()}
    def stamp(msg):
        return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    # the driver's state against the truth sample closest in time (both stamped at measurement)
    truth = rec['truth'].messages[-10]
    state = min(rec['states'].messages, key=lambda m: abs(stamp(m) - stamp(truth)))
    assert abs(stamp(state) - stamp(truth)) < 0.005
    np.testing.assert_allclose(state.position, truth.position, atol=0.01)
    # the sensor reads the truth force in its own frame: same magnitude
    f_sensor = np.linalg.norm([getattr(rec['hand'].last.wrench.force, a) for a in 'xyz'])
    f_truth = np.linalg.norm([getattr(rec['truth_hand'].last.wrench.force, a) for a in 'xyz'])
    assert abs(f_sensor - f_truth) < 0.5 + 0.2 * f_truth


def test_commanded_torque_is_applied_then_silent_motor_faults(processes):
    probe, rec, procs = processes
    assert call(probe, Trigger, '/motor_driver/enable').success
    pub = probe.create_publisher(JointState, '/exo/command', 10)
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
    np.testing.assert_allclose(rec['truth'].last.effort, target, atol=TORQUE_QUANTUM)
    assert set_param(probe, 'mock_hardware', 'fault_silent_motor', 1).successful
    push([0.3, 0.9, -0.4, 0.2], 1.0)
    effort = np.array(rec['truth'].last.effort)
    assert np.all(np.abs(effort[1:]) <= TORQUE_QUANTUM), effort  # motor 1 cannot hear us

    def error_reported():
        return any(s.level == DiagnosticStatus.ERROR and 'silent' in s.message
                   for m in rec['diagnostics'].messages for s in m.status)
    assert wait_for(error_reported, 3.0)
    assert set_param(probe, 'mock_hardware', 'fault_silent_motor', 0).successful
    call(probe, Trigger, '/motor_driver/disable')


def test_unknown_interface_is_refused_with_a_message(ros):
    out = subprocess.run([str(BIN / 'motor_driver'), '--ros-args', '-p',
                          'can_interface:=pcan'], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert 'can_interface' in out.stderr and 'Traceback' not in out.stderr


def test_environment_is_loopback_only():
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
