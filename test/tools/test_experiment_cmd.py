"""`exo-teleop experiment`: the paper's protocol on the node graph, in lockstep (fast,
deterministic) and one short real-time transparency pair.

The claims are checked here on the metrics the command computed from its own bags; those
metric functions are checked against hand-built series in test_experiment_metrics.py.
"""

import json
import socket
import subprocess
import sys

import pytest
from ros_helpers import free_port, messages_by_topic

CLI = [sys.executable, '-m', 'exo_teleop.tools.cli', 'experiment']


def experiment(tmp_path, name: str, *args: str, timeout_s: float = 600.0) -> dict:
    out = tmp_path / name
    result = subprocess.run([*CLI, *args, '--out', str(out), '--json'], capture_output=True,
                            text=True, timeout=timeout_s)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-4000:]
    data = json.loads(result.stdout)
    assert set(data) == {'experiment', 'hardware', 'config', 'metrics', 'bags', 'loop', 'health'}
    assert (out / 'report.md').exists()
    return data


@pytest.mark.lockstep
def test_tracking_in_lockstep_pd_is_at_least_twice_worse_than_pd_mo_and_rbf(tmp_path):
    # 2 s approach, 1 s ramp, 7 s on the circle (the last 5 s judged); the three sessions at
    # once (simulated time: the same numbers however many share the host)
    data = experiment(tmp_path, 'tracking', 'tracking', '--hardware', 'lockstep',
                      '--jobs', '3', '--duration', '10', '--simulation', 'wire')
    rms = data['metrics']['task_rms_last5_m']
    assert rms['pd_mo'] < 0.01, rms  # it tracks the 5 cm circle (mm, not cm)
    assert rms['pd'] >= 2.0 * rms['pd_mo'], rms
    assert rms['pd'] >= 2.0 * rms['rbf'], rms
    full = json.loads((tmp_path / 'tracking' / 'result.json').read_text())
    assert full['simulation'] == {}  # --simulation wire: only the one with the wire
    for c, value in rms.items():  # each within 10 % of the offline simulation with the wire's
        wired = full['simulation_wire']['task_rms_last5_m'][c]
        assert abs(value / wired - 1.0) < 0.10, (c, value, wired)  # effects (delay, quanta)
    assert set(data['bags']) == {'pd', 'pd_mo', 'rbf'}
    assert (tmp_path / 'tracking' / 'tracking.png').exists()


@pytest.mark.lockstep
def test_estimation_in_lockstep_the_observer_converges_before_the_rbf(tmp_path):
    # 8 s: the observer's t10 is ~0.4 s, the RBF's ~2.2 s (12 s runs gave the same)
    data = experiment(tmp_path, 'estimation', 'estimation', '--hardware', 'lockstep',
                      '--duration', '8', '--simulation', 'wire')
    t10 = data['metrics']['t10_s']
    assert t10['mo'] is not None, t10
    assert t10['rbf'] is None or t10['mo'] < t10['rbf'], t10
    # within 10 % of the simulation with the wire's effects (and the graph's 50 centres)
    full = json.loads((tmp_path / 'estimation' / 'result.json').read_text())
    for key in ('t10_s', 'rms_error_Nm'):
        for name, value in data['metrics'][key].items():
            wired = full['simulation_wire'][key][name]
            assert value == pytest.approx(wired, rel=0.1), (key, name, value, wired)


@pytest.mark.lockstep
def test_transparency_in_lockstep_every_controller_halves_the_interaction(tmp_path):
    # 2 s settling, then one 4 s period of the arm; two sessions at once
    data = experiment(tmp_path, 'transp', 'transparency', '--hardware', 'lockstep',
                      '--jobs', '2', '--duration', '6', '--simulation', 'wire')
    metrics = data['metrics']
    for key in ('interaction_torque_rms_Nm', 'interaction_force_rms_N',
                'truth_interaction_torque_rms_Nm'):
        zero = metrics[key]['zero']
        for c in ('pd', 'pd_mo', 'rbf'):
            assert metrics[key][c] <= 0.6 * zero, (key, c, metrics[key])
    # the F/T sensors' joint torque and the plant's own agree; and both the simulation's
    full = json.loads((tmp_path / 'transp' / 'result.json').read_text())
    for c, truth in metrics['truth_interaction_torque_rms_Nm'].items():
        assert metrics['interaction_torque_rms_Nm'][c] == pytest.approx(truth, rel=0.1)
        wired = full['simulation_wire']['interaction_torque_rms_Nm'][c]
        assert truth == pytest.approx(wired, rel=0.1), (c, truth, wired)


@pytest.mark.lockstep
def test_two_lockstep_runs_with_one_seed_give_the_same_messages_and_metrics(tmp_path):
    args = ('transparency', '--hardware', 'lockstep', '--controllers', 'pd_mo',
            '--duration', '3.1', '--seed', '3', '--simulation', 'none')  # the shortest
    first = experiment(tmp_path, 'a', *args)
    second = experiment(tmp_path, 'b', *args, '--jobs', '2')  # both sessions at once
    assert first['metrics'] == second['metrics']
    for label in ('zero', 'pd_mo'):  # every message of every topic but /diagnostics, decoded
        ours, theirs = (messages_by_topic(run['bags'][label]) for run in (first, second))
        assert sorted(ours) == sorted(theirs), label
        for topic in ('/exo/joint_states', '/exo/command', '/exo/ft/hand',
                      '/mock/truth/joint_states'):
            assert len(ours[topic]) > 100, (label, topic, len(ours[topic]))
        for topic in ours:
            assert ours[topic] == theirs[topic], (label, topic)
        # a joint state and its command in every cycle but the first (no reply yet)
        timeline = json.loads((tmp_path / 'a' / 'logs' / label / 'timeline.json').read_text())
        assert len(ours['/exo/joint_states']) == len(ours['/exo/command']) == \
            timeline['cycles'] - 1, (label, timeline['cycles'])
    report = (tmp_path / 'a' / 'report.md').read_text()  # no offline simulation: its columns -
    rows = [line for line in report.splitlines() if line.startswith('| interaction_')]
    assert rows and all(line.endswith('| - | - |') for line in rows), rows


@pytest.mark.realtime  # judged in real time: `make test` runs it alone
def test_transparency_in_real_time_pd_mo_against_zero(tmp_path):
    udp = socket.SOCK_DGRAM
    ports = [f'mock_hardware.socketcand_port={free_port()}',
             f'mock_hardware.elbow.port={free_port(udp)}',
             f'mock_hardware.hand.port={free_port(udp)}']
    # 2 s settling and one 4 s period of the arm, as in lockstep; no offline simulation:
    # nothing here compares with it
    args = ['transparency', '--hardware', 'mock', '--controllers', 'pd_mo', '--duration', '6',
            '--simulation', 'none']
    for item in ports:
        args += ['--set', item]
    data = experiment(tmp_path, 'rt', *args)
    health = data['health']
    # on any host: no fault of the driver (a silence of the emulated motors themselves, the
    # mock starved by the host, is told apart: session_diagnostics), and pd_mo commanded
    # torque (the session ran as asked) unless the emulation was starved
    for label in ('zero', 'pd_mo'):
        assert not health[label]['driver_faults'], (label, health[label])
    if not health['pd_mo']['faults']:
        assert health['pd_mo']['commanded_fraction'] >= 0.9, health['pd_mo']
    report = (tmp_path / 'rt' / 'report.md').read_text()
    assert 'loop rate [Hz]' in report and 'ran as asked' in report
    # the paper's claim is judged where the host held the loop (docs: >= 950 Hz, state age
    # p99 <= 5 ms) and the mock's plant kept real time; control quality on a slower host is
    # judged in lockstep (test above), the report says why this run was not
    loop = data['loop']['pd_mo']
    held = loop['rate_hz'] >= 950.0 and loop['state_age_ms_p99'] <= 5.0 and \
        all(h['valid'] for h in health.values())
    if held:
        for key in ('interaction_torque_rms_Nm', 'interaction_force_rms_N'):
            values = data['metrics'][key]
            assert values['pd_mo'] <= 0.6 * values['zero'], (key, values, loop)


def test_real_hardware_needs_a_socketcan_config(tmp_path):
    result = subprocess.run([*CLI, 'tracking', '--hardware', 'real', '--out', str(tmp_path)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert 'socketcan' in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_parallel_sessions_are_refused_in_real_time(tmp_path):
    result = subprocess.run([*CLI, 'transparency', '--hardware', 'mock', '--jobs', '2',
                             '--out', str(tmp_path)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2
    assert '--jobs' in result.stderr and len(result.stderr.strip().splitlines()) == 1
