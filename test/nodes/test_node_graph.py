"""The whole node graph in real time against mock_hardware in its own process.

Default: `exo-teleop bringup` as a user runs it (config/bringup.yaml: the real-time loop at
1 kHz, torque mode, the paper's gains). Timing and faults are judged here, with tolerances
for a loaded 2-core machine; control quality is judged tightly in lockstep
(test_lockstep.py). Metrics come from the recorded bag and the mock's ground truth.
"""

import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from argparse import Namespace
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from repo_paths import REPO
from ros_helpers import Graph, Recorder, call, enable_motors, free_port, wait_for
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from exo_teleop.nodes.common import stamp_s
from exo_teleop.tools import bringup
from exo_teleop.tools.report_cmd import load_series
from exo_teleop.tools.session_diagnostics import (
    SILENT_FAULT,
    SessionDiagnostics,
    read_session_diagnostics,
)

# the sessions are judged in real time (`make test` runs them alone); refused options
# and the plan are not
REALTIME = pytest.mark.realtime

BRINGUP = REPO / 'config' / 'bringup.yaml'
DEMO = REPO / 'config' / 'demo.yaml'
ENABLED_TIMEOUT_S = 60.0
TORQUE_LIMIT_NM = 20.0


def port_settings() -> list[str]:
    udp = socket.SOCK_DGRAM
    return [f'mock_hardware.socketcand_port={free_port()}',
            f'mock_hardware.elbow.port={free_port(udp)}',
            f'mock_hardware.hand.port={free_port(udp)}']


class Bringup:
    """`exo-teleop bringup` as a child process; its output lines collected in a thread."""

    def __init__(self, tmp_path: Path, *args: str, config: Path = BRINGUP):
        self.bag = tmp_path / 'bag'
        self.logs = tmp_path / 'logs'
        argv = [sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup', '--config', str(config),
                '--record', str(self.bag), '--log-dir', str(self.logs), *args]
        for setting in port_settings():
            argv += ['--set', setting]
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True)
        self.lines = []
        self.enabled_unix_s = None
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())
            if 'motors enabled' in line:
                self.enabled_unix_s = time.time()

    def wait_enabled(self):
        assert wait_for(lambda: self.enabled_unix_s or self.proc.poll() is not None,
                        ENABLED_TIMEOUT_S, 0.05), self.output()
        assert self.enabled_unix_s, self.output()

    def wait(self, timeout_s: float) -> int:
        try:
            return self.proc.wait(timeout=timeout_s)
        finally:
            if self.proc.poll() is None:
                self.proc.send_signal(signal.SIGINT)
                self.proc.wait(timeout=30)

    def stop(self, timeout_s: float) -> int:
        """SIGINT (the bringup stops as at the end of --duration: motors disabled, the bag
        closed) once the test has what it came for; the exit code."""
        self.proc.send_signal(signal.SIGINT)
        return self.wait(timeout_s)

    def output(self) -> str:
        return '\n'.join(self.lines[-40:])


def window(entry, start_s, end_s):
    return (entry['stamp'] >= start_s) & (entry['stamp'] < end_s)


def interaction_torque_rms(series: dict, start_s: float, end_s: float) -> float:
    """RMS of |J_e^T f_e + J_h^T f_h| from the plant's own truth, stamps in [start, end)."""
    entry = series['/mock/truth/external_torque']
    tau = entry['values']['effort'][window(entry, start_s, end_s)]
    assert len(tau) > 300, len(tau)
    return math.sqrt(np.mean(np.sum(tau ** 2, axis=1)))


def loop_rate_hz(diag: SessionDiagnostics) -> float:
    """The loop's median rate [Hz] over the session's 'rt_loop: loop' diagnostics (after
    start-up); nan without any."""
    rates = [float(d['rate_hz']) for d in diag.loop[2:]]
    return float(np.median(rates)) if rates else math.nan


def loop_held(diag: SessionDiagnostics) -> bool:
    """Whether the loop held 1 kHz by the node-graph docs rule: median rate >= 950 Hz and median
    state age p99 <= 5 ms over the session's 'rt_loop: loop' diagnostics (after start-up)."""
    ages = [float(d['state_age_p99_ms']) for d in diag.loop[2:]]
    return loop_rate_hz(diag) >= 950.0 and np.median(ages) <= 5.0


def mock_kept_real_time(diag: SessionDiagnostics) -> bool:
    """Whether mock_hardware's plant kept real time: at most 1 % of its steps dropped (its
    diagnostics in the bag). A host too slow for it measures the simulator, not the
    controller: control quality is then not judged here."""
    return diag.plant_dropped is not None and diag.plant_dropped <= 0.01


@REALTIME
def test_default_session_is_smooth_answers_every_state_and_is_transparent(tmp_path):
    """The default session (bringup.yaml, loop, 1 kHz, arm attached), recorded: admittance +
    pd_mo for 7 s, then off and zero torque for 7 s."""
    run = Bringup(tmp_path, '--duration', '14', '--switch-off', '7')
    run.wait_enabled()
    assert run.wait(120) == 0, run.output()
    series = load_series(run.bag)['series']
    js, cmd = series['/exo/joint_states'], series['/exo/command']
    # every joint state the loop published is in the bag (the compose process's own count,
    # its log's last line) and was answered, in order
    log = (run.logs / 'compose.log').read_text().splitlines()
    published = json.loads(next(line for line in reversed(log)
                                if line.startswith('compose: published '))[19:])
    assert len(js['stamp']) == published['/exo/joint_states'] > 200, \
        (len(js['stamp']), published)
    assert np.array_equal(js['stamp'], cmd['stamp'][-len(js['stamp']):]) or \
        np.array_equal(js['stamp'], cmd['stamp']), (len(js['stamp']), len(cmd['stamp']))
    # on any host: no motor fault (a false trip by a slow host is a bug); a silence of the
    # emulated motors themselves (the mock starved by the host) is not the driver's
    # (session_diagnostics). Where the mock fell behind real time, the physics is not the
    # arm's: quality is not judged, and the test says so.
    diag = read_session_diagnostics(run.bag)
    assert diag.driver_faults() == [], (diag.faults, diag.reply_gap_ms)
    if diag.faults:
        pytest.skip(f'quality not judged: the host starved the emulated motors: '
                    f'{diag.faults[0]}')
    if not mock_kept_real_time(diag):
        pytest.skip(f'quality not judged: the mock dropped {diag.plant_dropped!r} of its plant '
                    'steps (more than 1 %): not the arm\'s physics')
    # smooth: no joint at the torque limit in more than 0.5 % of the samples where the host
    # held the loop (docs: rate >= 950 Hz, state age p99 <= 5 ms); on a host that could not
    # (told to use the fallback) only sustained saturation (> 5 %) fails
    tau = np.abs(js['values']['effort'])
    at_limit = np.mean(tau >= 0.99 * TORQUE_LIMIT_NM, axis=0)
    held = loop_held(diag)
    assert at_limit.max() <= (0.005 if held else 0.05), (at_limit, held)
    # no jolt: the first second after engaging within 1.5x of the steady seconds after it
    engaged = run.enabled_unix_s
    first = tau[window(js, engaged, engaged + 1.0)].max()
    steady = tau[window(js, engaged + 1.0, engaged + 6.0)].max()
    assert first <= 1.5 * steady, (first, steady)
    # transparent: the interaction torque with admittance on <= 0.6x that at zero torque
    # where the loop held; <= 0.85x (the fallback's bound) down to 600 Hz. Below 600 Hz (a
    # host the docs send to the fallback; the gains are the paper's, for 1 kHz) it is not
    # judged, and the test says so.
    switch = engaged + 7.0
    on = interaction_torque_rms(series, engaged + 2.0, switch)
    off = interaction_torque_rms(series, switch + 1.0, switch + 6.0)
    rate_hz = loop_rate_hz(diag)
    if not held and rate_hz < 600.0:
        pytest.skip(f'transparency not judged: the loop ran at {rate_hz:.0f} Hz (< 600 Hz); '
                    f'on / off interaction torque {on:.3f} / {off:.3f} N m')
    assert on <= (0.6 if held else 0.85) * off, (on, off, held, rate_hz)


@REALTIME
def test_separate_processes_fallback_still_lowers_the_interaction_force(tmp_path):
    """--topology separate with config/demo.yaml (250 Hz, PD in the motors): the documented
    fallback for hosts that cannot hold the 1 kHz loop."""
    run = Bringup(tmp_path, '--topology', 'separate', '--reference', 'admittance',
                  '--scenario', 'sinusoid', '--mode', 'pd_mo', '--duration', '12',
                  '--switch-off', '6', config=DEMO)
    run.wait_enabled()
    assert run.wait(90) == 0, run.output()
    switch = run.enabled_unix_s + 6.0
    diag = read_session_diagnostics(run.bag, run.enabled_unix_s + 2.0, switch)
    assert diag.driver_faults() == [], (diag.faults, diag.reply_gap_ms)
    if not mock_kept_real_time(read_session_diagnostics(run.bag)):
        pytest.skip('the mock fell behind real time: not the arm\'s physics')
    if diag.faults:
        pytest.skip(f'the host starved the emulated motors: {diag.faults[0]}')
    stale = diag.driver_stale
    assert stale is not None, 'no motor_driver diagnostics in the window'
    if stale > 0.05:  # the arm got zero torque, not the controller's: not its physics
        pytest.skip(f'{100 * stale:.0f} % of the driver\'s cycles had no fresh command: '
                    'this host cannot run even the fallback graph')
    series = load_series(run.bag)['series']
    forces = {}
    for label, (start, end) in {'on': (run.enabled_unix_s + 2.0, switch),
                                'off': (switch + 1.0, switch + 5.0)}.items():
        parts = []
        for name in ('elbow', 'hand'):
            entry = series[f'/mock/truth/wrench/{name}']  # exo_base, from the plant itself
            parts.append(entry['values']['wrench'][window(entry, start, end), :3])
        n = min(len(p) for p in parts)
        assert n > 200, (label, n)
        stacked = np.hstack([parts[0][:n], parts[1][:n]])
        forces[label] = math.sqrt(np.mean(np.sum(stacked ** 2, axis=1)))
    assert forces['on'] < 0.85 * forces['off'], forces


@REALTIME
def test_sigterm_disables_the_motors_first_then_stops_everything(tmp_path):
    run = Bringup(tmp_path, '--reference', 'admittance')
    run.wait_enabled()
    time.sleep(1.0)
    run.proc.send_signal(signal.SIGTERM)
    assert run.wait(60) == 0, run.output()
    text = '\n'.join(run.lines)
    assert text.index('motors disabled') < text.index('all processes stopped'), text
    leftover = subprocess.run(['pgrep', '-f', str(run.logs)], capture_output=True, text=True)
    assert leftover.stdout.strip() == '', leftover.stdout
    loop_log = (run.logs / 'compose.log').read_text()
    assert '[motor_driver]: disabled' in loop_log, loop_log[-2000:]


@REALTIME
def test_sigkill_of_the_bringup_leaves_no_child_and_the_next_one_starts(tmp_path):
    """A CI timeout or the OOM killer: every child dies with the bringup (PR_SET_PDEATHSIG),
    within 3 s, and the next bringup gets the ports and enables the motors."""
    first = Bringup(tmp_path / 'first', '--reference', 'admittance')
    first.wait_enabled()
    assert subprocess.run(['pgrep', '-f', str(first.logs)], capture_output=True,
                          text=True).stdout.strip()
    first.proc.send_signal(signal.SIGKILL)
    first.proc.wait(timeout=10)
    killed = time.monotonic()
    assert wait_for(lambda: not subprocess.run(['pgrep', '-f', str(first.logs)],
                                               capture_output=True).stdout.strip(), 3.0), \
        subprocess.run(['pgrep', '-af', str(first.logs)], capture_output=True, text=True).stdout
    assert time.monotonic() - killed <= 3.5
    loop_log = (first.logs / 'compose.log').read_text()
    assert 'Traceback' not in loop_log, loop_log[-2000:]
    # the same ports again: nothing holds them any more
    argv = list(first.proc.args)
    second = subprocess.Popen([*argv[:argv.index('--record')], '--duration', '2',
                               *argv[argv.index('--set'):]], stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
    out, _ = second.communicate(timeout=120)
    assert second.returncode == 0 and 'motors enabled' in out, out[-2000:]


@REALTIME
def test_a_mock_session_stays_on_this_host_whatever_the_variables_say(tmp_path):
    """With ROS_AUTOMATIC_DISCOVERY_RANGE and ROS_DOMAIN_ID unset (a user who activated the
    venv instead of sourcing env.sh), a mock session is host-local, picks a domain of its own
    and says so. With the network settings of a two-host deployment it is still host-local
    (only the teleop link may reach the network) and keeps the user's domain."""
    import os
    env = {k: v for k, v in os.environ.items()
           if k not in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')}
    argv = [sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup', '--lockstep', '--rate',
            '0', '--duration', '0.5', '--log-dir', str(tmp_path / 'logs')]
    out = subprocess.run(argv, capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    line = next(x for x in out.stdout.splitlines() if 'DDS:' in x)
    assert 'host-local' in line and 'chosen by the bringup' in line, line
    domain = int(line.split('domain ')[1].split()[0])
    assert bringup.PRIVATE_DOMAINS[0] <= domain < bringup.PRIVATE_DOMAINS[1], line
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET', ROS_STATIC_PEERS='10.1.2.3',
               ROS_DOMAIN_ID='77')
    out = subprocess.run(argv, capture_output=True, text=True, timeout=120, env=env)
    assert 'DDS: host-local (UDP on 127.0.0.1 only), domain 77\n' in out.stdout, \
        out.stdout[-2000:]


@REALTIME
def test_killed_controller_leaves_the_motors_at_zero_torque_within_the_watchdog(ros, tmp_path):
    """The loop runs driver, sensors, observer and admittance; the controller is a process of
    its own (its commands then come over DDS) and is killed: only the driver's watchdog
    acts, in the loop thread."""
    config = bringup.load_config(str(BRINGUP))
    # the emulated devices as hardware (SCHED_FIFO, as mock_hardware.yaml and the load test):
    # at the bringup's normal scheduling, beside a busy process, the starved emulator and
    # controller sometimes never got torque flowing (1 of 17 runs) before the kill
    # a 0.3 s watchdog: the controller's commands come over DDS, on a slow host 130-270 ms
    # late, and torque must flow before the kill; the bound below follows it.
    # The controller process SCHED_FIFO too, as a rig would run it: at normal scheduling,
    # beside the busy process of the 50-run loop, its commands came past the watchdog for
    # 20 s (torque never flowed, 2 of 30 runs)
    # The loop at 250 Hz, the rate the docs give a controller in a process of its own
    # (config/demo.yaml): at 1 kHz on a slow 2-core host the loop thread
    # overran at 100 % of a core and the controller, fed ~1200 messages a second over DDS,
    # answered states 0.3-0.7 s old: the watchdog rightly refused them all and torque never
    # flowed (3 of 3 runs). The watchdog under test does not depend on the rate.
    bringup.apply_overrides(config, [*port_settings(), 'mock_hardware.thread_priority=60',
                                     'motor_driver.command_timeout_s=0.3',
                                     'motor_driver.rate_hz=250.0'])
    args = Namespace(mode='pd_mo', scenario='sinusoid', record=None, compose=False,
                     executor=None, reference='admittance', teleop=None, lockstep=False,
                     topology='loop', recorder='inprocess', at=[])
    names = bringup.plan(args, config)
    params = tmp_path / 'params.yaml'
    bringup.write_params(config, params)
    timeout_s = config['motor_driver']['command_timeout_s']
    # every child on one executor kind (EXO_TEST_EXECUTOR, events by default; the README's
    # 50-run loop runs both)
    executor = os.environ.get('EXO_TEST_EXECUTOR', 'events')
    ros_args = ['--ros-args', '--params-file', str(params), '-p', f'executor:={executor}']
    py = [sys.executable, '-m']
    loop_nodes = [n for n in bringup.loop_members(args, names) if n != 'controller']
    children = [bringup.Child('mock_hardware', py + ['exo_teleop.nodes.mock_hardware']
                              + ros_args, tmp_path / 'mock.log'),
                bringup.Child('compose', py + ['exo_teleop.nodes.compose', '--topology', 'loop',
                                               '--executor', executor, '--nodes',
                                               ','.join(loop_nodes)] + ros_args,
                              tmp_path / 'compose.log'),
                bringup.Child('controller', py + ['exo_teleop.nodes.controller'] + ros_args,
                              tmp_path / 'controller.log', priority=50)]
    probe = rclpy.create_node('watchdog_probe')
    graph = Graph(probe)
    # keep the newest 50 only: a probe starved beside the SCHED_FIFO session (and the busy
    # process of the 50-run loop) fell 10 s behind the 100 Hz truth with a deep queue
    # (950 samples after the kill, the newest stamped 0.17 s after it)
    truth = Recorder(probe, JointState, '/mock/truth/joint_states', 50)
    try:
        assert wait_for(lambda: truth.messages, 60.0), 'no truth'
        time.sleep(3.0)  # the controller's first commands
        assert enable_motors(probe, timeout_s=30.0).success
        # 15 s: this probe is a normal process beside the SCHED_FIFO graph and the busy
        # process of the 50-run loop (5 s did not do in 1 of 85 runs)
        assert call(probe, Trigger, '/admittance/enable', timeout_s=15.0).success
        # the controller holds the arm against gravity: torque flows (in the last 100 truth
        # samples: on a slow host its commands come over DDS late, some past the watchdog)
        assert wait_for(lambda: truth.messages and max(
            abs(x) for m in truth.messages[-100:] for x in m.effort) > 0.5, 20.0)
        controller = children[-1]
        controller.proc.send_signal(signal.SIGKILL)
        killed = time.time()
        controller.proc.wait(timeout=10)
        count_at_kill = len(truth.messages)
        assert wait_for(lambda: stamp_s(truth.messages[-1]) > killed + 2.0, 20.0), (
            f'{len(truth.messages) - count_at_kill} truth samples since the kill, the last '
            f'stamped {stamp_s(truth.messages[-1]) - killed:+.3f} s from it')
        truth.close()
        # the watchdog applies a command only while the state it answers is younger than
        # timeout_s, and every state the dead controller answered is older than the kill: from
        # killed + timeout_s + one truth period (10 ms) + the stall margin of the host on, the
        # arm gets no torque, however late its last commands were delivered
        bound = killed + timeout_s + 0.15
        after = [max(abs(x) for x in msg.effort) for msg in truth.messages
                 if stamp_s(msg) > bound]
        assert len(after) > 20, len(after)
        assert max(after) < 0.02, f'torque after the watchdog: {max(after):.3f} N m'
    finally:
        graph.close()
        for child in reversed(children):
            child.stop()


@REALTIME
def test_a_silent_motor_faults_the_loop_to_zero_torque(ros, tmp_path):
    """The default session; one motor stops answering (mock fault): the driver, in the loop
    thread, faults the chain, every other motor gets zero torque, and the bringup reports
    the ERROR."""
    run = Bringup(tmp_path, '--reference', 'admittance', '--duration', '12')
    probe = rclpy.create_node('fault_probe')
    graph = Graph(probe)
    truth = Recorder(probe, JointState, '/mock/truth/joint_states', 50)  # the newest (above)
    try:
        run.wait_enabled()
        # gravity is held (the probe is a normal process beside the session's real-time
        # threads: a CI run had not heard the truth with torque in 10 s)
        assert wait_for(lambda: truth.messages and max(
            abs(x) for x in truth.messages[-1].effort) > 0.5, 30.0)
        request = SetParameters.Request(parameters=[ParameterMsg(
            name='fault_silent_motor', value=ParameterValue(
                type=ParameterType.PARAMETER_INTEGER, integer_value=2))])
        result = call(probe, SetParameters, '/mock_hardware/set_parameters', request, 15.0)
        assert result.results[0].successful
        silenced = time.time()
        assert wait_for(lambda: any('ERROR' in line and 'silent' in line
                                    for line in run.lines), 10.0), run.output()
        assert wait_for(lambda: stamp_s(truth.messages[-1]) > silenced + 1.0, 20.0)
        truth.close()
        late = [m for m in truth.messages if stamp_s(m) > silenced + 0.5]
        assert late
        for msg in late:  # motor 2 (shoulder_2) cannot hear us; the others are at zero
            others = [abs(x) for i, x in enumerate(msg.effort) if i != 1]
            assert max(others) < 0.02, msg.effort
    finally:
        graph.close()
    assert run.stop(60) == 0, run.output()  # the fault is judged: no need to run out the 12 s
    # the recorded fault names the motor, in the words the session tools read (unless a
    # starved emulator latched a silence of its own first: docs/faults.md)
    diag = read_session_diagnostics(run.bag)
    assert any(f.startswith('motor 2 (shoulder_2)') and SILENT_FAULT.search(f)
               for f in diag.faults) or not diag.driver_faults(), diag.faults


def test_bringup_refuses_bad_options_in_one_line(tmp_path):
    cli = [sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup']
    for extra, words in ((['--config', str(tmp_path / 'none.yaml')], '--config'),
                         (['--set', 'controller_mode=pd'], '--set'),
                         (['--report', str(tmp_path / 'r')], '--record'),
                         (['--at', '1:enable'], '--at'),
                         (['--lockstep', '--teleop'], '--lockstep'),
                         (['--lockstep', '--at', 'soon:enable'], '--at'),
                         (['--record', str(REPO)], 'not empty')):
        result = subprocess.run(cli + extra, capture_output=True, text=True, timeout=60)
        assert result.returncode == 2, result
        assert words in result.stderr and len(result.stderr.strip().splitlines()) == 1, \
            result.stderr


def plan_args(**changes) -> Namespace:
    base = dict(mode=None, scenario=None, record=None, compose=False, executor=None,
                reference='trajectory', teleop=None, lockstep=False, topology='loop',
                recorder='inprocess', at=[], switch_off=None, duration=0.0)
    return Namespace(**{**base, **changes})


@pytest.mark.parametrize('interface, mock', [('socketcand', True), ('socketcan', False)])
def test_plan_starts_the_mock_unless_the_driver_names_real_can(interface, mock):
    config = {'motor_driver': {'can_interface': interface},
              'mock_hardware': {'socketcand_port': 1234, 'elbow.port': 5, 'hand.port': 6}}
    args = plan_args()
    names = bringup.plan(args, config)
    assert ('mock_hardware' in names) == mock
    assert 'trajectory' in names and 'admittance' not in names
    assert 'mock_hardware' not in bringup.loop_members(args, names)
    if mock:
        assert config['motor_driver']['socketcand_port'] == 1234
        assert config['ft_sensor']['hand.port'] == 6


def test_plan_for_lockstep_puts_the_mock_in_the_loop_on_in_process_links():
    config = {'motor_driver': {'can_interface': 'socketcand', 'rate_hz': 500.0}}
    args = plan_args(lockstep=True, record='bag', reference='admittance')
    names = bringup.plan(args, config)
    assert bringup.loop_members(args, names) == names  # one process, recorder included
    assert names[0] == 'mock_hardware' and names[-1] == 'recorder'
    assert config['mock_hardware']['lockstep'] is True
    assert config['motor_driver']['can_interface'] == 'virtual'
    assert config['ft_sensor']['transport'] == 'inprocess'
    assert config['rt_loop']['rate_hz'] == 500.0
    assert config['admittance']['enable_on_start'] is False
    schedule = bringup.lockstep_schedule(args)
    assert schedule[:2] == [[0.5, 'enable'], [0.5, 'admittance_enable']]
