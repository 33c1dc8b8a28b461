"""`exo-teleop ctl` against a mock session (with the simulated follower), and against none.
Each subcommand is checked by what changed in the session: a topic, a parameter, a state the
nodes report; never by ctl's own words alone."""

import os
import subprocess
import sys
import time

import pytest
from ros_helpers import judged_on_a_working_host, output_of, start_logged, wait_for

# the tests against a session are judged in real time (`make test` runs them alone);
# bad input and no session are not
REALTIME = pytest.mark.realtime

CLI = [sys.executable, '-m', 'exo_teleop.tools.cli']


def ctl(*args, timeout_s=5.0):
    return subprocess.run([*CLI, 'ctl', '--timeout', str(timeout_s), *args],
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope='module')
def session(tmp_path_factory):
    logs = tmp_path_factory.mktemp('ctl_session')
    # the command line is under test here, not the fault rules: a 0.5 s silence timeout, so
    # that a host stalling the emulator's core for 100 ms (a CI run latched
    # "motor 1 silent for 101 ms" under test_enable_disable) does not fault the session
    proc = start_logged([*CLI, 'bringup', '--teleop', '--duration', '120', '--log-dir',
                         str(logs), '--set', 'motor_driver.silent_timeout_s=0.5'],
                        logs / 'bringup.out')
    assert wait_for(lambda: 'motors enabled' in output_of(proc) or proc.poll() is not None,
                    90.0, 0.1), output_of(proc)[-3000:]
    assert 'motors enabled' in output_of(proc), output_of(proc)[-3000:]
    yield proc
    proc.terminate()
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:  # its children die with it (PR_SET_PDEATHSIG)
        proc.kill()
        proc.wait()
        raise


@pytest.fixture(scope='module')
def ctl_session(session):
    """ctl's own Session, in this process: the subcommands through ctl_cmd.dispatch (the
    path the command line takes after parsing), checked with the same node's eyes."""
    from exo_teleop.tools.ctl_cmd import Session
    saved = dict(os.environ)  # Session makes this process host-local: undone afterwards
    s = Session(timeout_s=10.0)
    yield s
    s.close()
    os.environ.clear()
    os.environ.update(saved)


def do(s, action, *args):
    from exo_teleop.tools.ctl_cmd import check_input, dispatch
    check_input(action, list(args))
    return dispatch(s, action, list(args))


def elbow_status(s, wanted: str, within_s: float = 15.0) -> str:
    """The elbow driver's status message once it reads `wanted`, or the last one heard in
    `within_s` ('' if none). A participant this test process has just made can take seconds
    to discover the session's publishers on a loaded host, so no fixed window."""
    end, message = time.monotonic() + within_s, ''
    while time.monotonic() < end and message != wanted:
        found = s.diagnostics(2.5).get('motor_driver: elbow')
        message = found.message if found else message
    return message


def count_messages(s, topic: str, seconds=1.5) -> int:
    from sensor_msgs.msg import JointState
    got = []
    sub = s.node.create_subscription(JointState, topic, got.append, 100)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        s.rclpy.spin_once(s.node, timeout_sec=0.05)
    s.node.destroy_subscription(sub)
    return len(got)


# first, before the session: beside its real-time threads every process here is slower
@pytest.mark.parametrize('args,words', [
    (('mode', 'fast'), 'mode: must be one of'),
    (('param', 'set', 'controller'), 'usage'),
    (('admittance', 'maybe'), 'on or off'),
    (('clutch',), 'usage'),
])
def test_bad_input_is_one_line_and_exit_2(args, words):
    out = ctl(*args, timeout_s=1.0)
    assert out.returncode == 2 and words in out.stderr, out
    assert len(out.stderr.strip().splitlines()) == 1 and 'Traceback' not in out.stderr


def test_no_session_fails_cleanly(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID='231')  # nobody there
    for args in (('status',), ('enable',), ('param', 'get', 'controller', 'mode')):
        out = subprocess.run([*CLI, 'ctl', '--timeout', '1', *args], capture_output=True,
                             text=True, timeout=60, env=env)
        assert out.returncode == 2 and 'is a session running' in out.stderr, out
        assert 'Traceback' not in out.stderr


@REALTIME
def test_the_command_line_status_and_a_refusal(session):
    # status shows each node's newest diagnostics (once a second): right after the session
    # enabled the motors and the admittance, the driver's or the admittance's last report may
    # still be from before, so up to 5 s until every one of them is the session's state
    wanted = ('motors      enabled', 'controller  mode pd_mo', 'admittance  on', 'loop ')
    end = time.monotonic() + 5.0
    while True:
        out = ctl('status')
        assert out.returncode == 0, out.stderr
        if all(w in out.stdout for w in wanted) or time.monotonic() > end:
            break
        time.sleep(0.5)
    assert all(w in out.stdout for w in wanted), out.stdout
    out = ctl('param', 'set', 'motor_driver', 'torque_limit_nm', '60')
    assert out.returncode == 1 and 'above its value at start' in out.stdout, out


@REALTIME
def test_through_the_bringup_status_and_disable_answer_a_person_at_once(session,
                                                                          ctl_session):
    """The command line reaches the bringup's own client (its socket, tools/operator.py):
    status within 3 s and disable within 2 s beside the running session (the bounds the
    operator's headroom asks for), the disable seen by the driver itself over DDS."""
    start = time.monotonic()
    out = ctl('--via', 'bringup', 'status')
    status_s = time.monotonic() - start
    assert out.returncode == 0, out.stderr
    assert 'motors      ' in out.stdout and 'loop ' in out.stdout, out.stdout
    start = time.monotonic()
    out = ctl('--via', 'bringup', 'disable')
    disable_s = time.monotonic() - start
    assert out.returncode == 0 and 'ok' in out.stdout, out
    assert elbow_status(ctl_session, 'disabled') == 'disabled'
    for _ in range(3):  # as test_enable_disable: a starved emulator may refuse once
        if ctl('--via', 'bringup', 'enable').returncode == 0:
            break
        time.sleep(0.3)
    assert elbow_status(ctl_session, 'enabled') == 'enabled'

    def check():  # a person's bounds: judged on a machine that gives the session its cores
        assert status_s <= 3.0 and disable_s <= 2.0, (status_s, disable_s)
    judged_on_a_working_host(check, 'the answer times')


def test_via_bringup_without_one_names_the_socket(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID='229')  # nobody there
    out = subprocess.run([*CLI, 'ctl', '--via', 'bringup', 'status'], capture_output=True,
                         text=True, timeout=60, env=env)
    assert out.returncode == 2 and 'no bringup on' in out.stderr and 'ctl_' in out.stderr, out


@REALTIME
def test_enable_disable(ctl_session, capsys):
    s = ctl_session
    assert do(s, 'disable') == 0
    assert elbow_status(s, 'disabled') == 'disabled'
    assert do(s, 'disable') == 0  # idempotent
    # the driver refuses while a motor has owed it a reply for 100 ms of its own running
    # time: a starved emulator (its core stalled, the driver's not) is such a motor, so up
    # to three tries, each refusal saying so; any other refusal fails at once
    for _ in range(3):
        capsys.readouterr()
        if do(s, 'enable') == 0:
            break
        assert 'has not answered in the last 100 ms' in capsys.readouterr().out
        time.sleep(0.3)
    else:
        raise AssertionError('enable refused three times: a motor never answered')
    assert elbow_status(s, 'enabled') == 'enabled'


@REALTIME
def test_mode_admittance_clutch_bias(ctl_session):
    s = ctl_session
    assert do(s, 'mode', 'pd') == 0
    assert s.get('controller', ['mode']) == {'mode': 'pd'}
    assert do(s, 'admittance', 'off') == 0
    # a reference published just before the disable can still be on its way out through the
    # broadcaster (outside subscribers get the loop's topics from its process): let it land
    count_messages(s, '/exo/reference', seconds=0.5)
    assert count_messages(s, '/exo/reference') == 0  # the admittance publishes no reference
    assert do(s, 'admittance', 'on') == 0
    assert count_messages(s, '/exo/reference') > 10
    assert do(s, 'clutch', 'off') == 0 and do(s, 'clutch', 'on') == 0
    assert do(s, 'bias') == 0
    assert do(s, 'mode', 'pd_mo') == 0


@REALTIME
def test_param_set_get_list(ctl_session):
    from exo_teleop.tools.ctl_cmd import CtlError
    s = ctl_session
    assert do(s, 'param', 'set', 'motor_driver', 'torque_limit_nm', '10') == 0  # int -> float
    assert s.get('motor_driver', ['torque_limit_nm']) == {'torque_limit_nm': 10.0}
    assert do(s, 'param', 'set', 'controller', 'kp_nm_rad', '[40, 40, 40, 40]') == 0
    assert s.get('controller', ['kp_nm_rad'])['kp_nm_rad'] == [40.0] * 4
    listing = s.list('controller')
    assert listing['mode'] == 'pd_mo' and 'kp_nm_rad' in listing
    with pytest.raises(CtlError, match='mode: expected str'):
        do(s, 'param', 'set', 'controller', 'mode', '3')


@REALTIME
def test_every_topic_of_the_live_session_is_in_the_interface_reference(ctl_session):
    """What a live session shows on the graph (ROS's own /rosout and /parameter_events
    aside) is in docs/interfaces.md, with its type."""
    from repo_paths import REPO
    reference = (REPO / 'docs' / 'interfaces.md').read_text()
    rows = {line.split('`')[1]: line.split('|')[2].strip()
            for line in reference.splitlines() if line.startswith('| `/')}
    end = time.monotonic() + 10.0
    seen = {}
    while time.monotonic() < end and len(seen) < 10:  # discovery takes a moment
        seen = dict(ctl_session.node.get_topic_names_and_types())
        ctl_session.rclpy.spin_once(ctl_session.node, timeout_sec=0.2)
    shown = {t: types for t, types in seen.items() if t not in ('/rosout', '/parameter_events')}
    assert {'/exo/joint_states', '/exo/command', '/teleop/feedback_torque'} <= set(shown), shown
    for topic, types in shown.items():
        assert topic in rows, f'{topic} is not in docs/interfaces.md'
        assert rows[topic] in types, (topic, rows[topic], types)
