"""motor_driver at its defaults (1 kHz, silent_timeout_s 20 ms), across processes, against four
MIT motors emulated over socketcand on 127.0.0.1, with a busy process on each core: a run of
torque commands without a fault (15 s in the suite, EXO_LOAD_TEST_S=60 for the acceptance
run); then a motor silenced faults within silent_timeout_s plus one check of the driver's
on-schedule time (a check credits one cycle, at most a quarter of the timeout when it came
late; the figure the fault message gives)."""

import os
import re
import socket
import subprocess
import sys
import threading
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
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

from exo_teleop.tools.session_diagnostics import SessionDiagnostics

# the suite runs 15 s (CI time); EXO_LOAD_TEST_S=60 is the faults issue's acceptance run
pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone

RUN_S = float(os.environ.get('EXO_LOAD_TEST_S', '15'))
SILENT_TIMEOUT_S = 0.02  # config/motor_driver.yaml
PERIOD_S = 0.001




def hog() -> subprocess.Popen:
    """A busy process that dies with this one, however this one dies."""
    from exo_teleop.nodes.common import die_with_parent
    return subprocess.Popen([sys.executable, '-c', 'while True: pass'],  # noqa: PLW1509
                            preexec_fn=die_with_parent(os.getpid()))


def faults(diagnostics: Recorder) -> list[str]:
    return [s.message for m in diagnostics.messages for s in m.status
            if s.level == DiagnosticStatus.ERROR and s.name.startswith('motor_driver')]


def session_diagnostics(diagnostics: Recorder) -> SessionDiagnostics:
    """The faults so far, with the emulator's longest reply gap (session_diagnostics tells a
    silence the emulator's own from the driver's)."""
    gaps = [float(kv.value) for m in diagnostics.messages for s in m.status
            if s.name == 'mock_hardware: plant' for kv in s.values
            if kv.key == 'can_reply_max_gap_ms']
    return SessionDiagnostics(faults=list(dict.fromkeys(faults(diagnostics))),
                              reply_gap_ms=max(gaps) if gaps else None)


def test_no_false_fault_under_load_and_a_silent_motor_faults_in_time(ros):
    port, elbow, hand = free_port(), free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_DGRAM)
    mock = start_node('mock_hardware', 'can_interface:=socketcand', f'socketcand_port:={port}',
                      f'elbow.port:={elbow}', f'hand.port:={hand}', 'scenario:=idle')
    time.sleep(1.5)  # the socketcand server listens before the driver connects
    driver = start_node('motor_driver', 'can_interface:=socketcand', f'socketcand_port:={port}')
    probe = rclpy.create_node('load_probe')
    graph = Graph(probe)
    diagnostics = Recorder(probe, DiagnosticArray, '/diagnostics', 100)
    hogs, stop = [], threading.Event()
    try:
        assert wait_for(lambda: diagnostics.messages, 20.0), 'no diagnostics'
        assert enable_motors(probe).success
        pub = probe.create_publisher(JointState, '/exo/command', 10)
        assert wait_for(lambda: pub.get_subscription_count() > 0, 15.0)

        def command_at_1khz():
            msg = JointState(name=['shoulder_1', 'shoulder_2', 'shoulder_3', 'elbow'],
                             effort=[0.2, 0.2, -0.2, 0.1])
            deadline = time.monotonic()
            while not stop.is_set():
                pub.publish(msg)
                deadline += PERIOD_S
                time.sleep(max(deadline - time.monotonic(), 0.0))
        sender = threading.Thread(target=command_at_1khz, daemon=True)
        sender.start()
        hogs = [hog(), hog()]  # a busy process on each core
        time.sleep(RUN_S)
        diag = session_diagnostics(diagnostics)
        assert not diag.driver_faults(), (diag.faults, diag.reply_gap_ms)
        if diag.faults:  # latched: the silent motor below cannot be judged
            pytest.skip(f'the host starved the emulated motors ({diag.reply_gap_ms:.0f} ms '
                        f'without a reply): {diag.faults[0]}')
        # now a motor really goes silent
        msg = ParameterMsg(name='fault_silent_motor', value=ParameterValue(
            type=ParameterType.PARAMETER_INTEGER, integer_value=2))
        result = call(probe, SetParameters, '/mock_hardware/set_parameters',
                      SetParameters.Request(parameters=[msg]), timeout_s=15.0).results[0]
        assert result.successful
        assert wait_for(lambda: faults(diagnostics), 10.0), 'the silent motor was not faulted'
    finally:
        stop.set()
        for p in hogs:
            p.kill()
            p.wait()
        graph.close()
        logs = {name: stop_process(p) for name, p in (('driver', driver), ('mock', mock))}
    message = faults(diagnostics)[0]
    found = re.search(r'motor 2 \(shoulder_2\) silent for (\d+) ms', message)
    assert found, (message, logs['driver'][-2000:])
    # on-schedule silence at the trip (ms, rounded): the timeout plus the last check's
    # credit, one cycle or up to a quarter of the timeout for a check that came late
    # (core.safety.SilenceDetector; one CI run counted 24 ms)
    credit_s = max(1.5 * PERIOD_S, SILENT_TIMEOUT_S / 4)
    assert int(found.group(1)) <= round((SILENT_TIMEOUT_S + credit_s) * 1e3) + 1, message
    for name, log in logs.items():
        assert 'Traceback' not in log, f'{name}:\n{log}'
