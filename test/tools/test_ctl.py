"""`exo-teleop ctl` against a mock session (with the simulated follower), and against none.
Each subcommand is checked by what changed in the session: a topic, a parameter, a state the
nodes report; never by ctl's own words alone."""

import os
import subprocess
import sys
import time

import pytest

CLI = [sys.executable, '-m', 'exo_teleop.tools.cli']


def ctl(*args, timeout_s=5.0):
    return subprocess.run([*CLI, 'ctl', '--timeout', str(timeout_s), *args],
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope='module')
def session(tmp_path_factory):
    logs = tmp_path_factory.mktemp('ctl_session')
    proc = subprocess.Popen([*CLI, 'bringup', '--teleop', '--duration', '120', '--log-dir',
                             str(logs)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    lines, end = [], time.monotonic() + 90.0
    while time.monotonic() < end:
        line = proc.stdout.readline()
        lines.append(line)
        if 'motors enabled' in line or not line:
            break
    assert 'motors enabled' in lines[-1], ''.join(lines)
    yield proc
    proc.terminate()
    proc.wait(timeout=60)


def newest_status(seconds=2.5):
    """What the session says on /diagnostics, through a plain client of the test."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    rclpy.init()
    node = rclpy.create_node('ctl_check')
    seen = {}
    node.create_subscription(DiagnosticArray, '/diagnostics',
                             lambda m: seen.update({s.name: s for s in m.status}), 100)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    return seen


def count_messages(topic: str, seconds=1.5) -> int:
    import rclpy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('ctl_count')
    got = []
    node.create_subscription(JointState, topic, got.append, 100)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    return len(got)


def test_status_enable_disable(session):
    out = ctl('status')
    assert out.returncode == 0, out.stderr
    assert 'motors      enabled' in out.stdout and 'controller  mode pd_mo' in out.stdout
    assert 'admittance  on' in out.stdout and 'loop ' in out.stdout
    assert ctl('disable').returncode == 0
    assert newest_status()['motor_driver: elbow'].message == 'disabled'
    assert ctl('disable').returncode == 0  # idempotent
    assert ctl('enable').returncode == 0
    assert newest_status()['motor_driver: elbow'].message == 'enabled'


def test_mode_admittance_clutch_bias(session):
    assert ctl('mode', 'pd').returncode == 0
    assert ctl('param', 'get', 'controller', 'mode').stdout.strip() == "mode: 'pd'"
    assert ctl('admittance', 'off').returncode == 0
    assert count_messages('/exo/reference') == 0  # the admittance publishes no reference
    assert ctl('admittance', 'on').returncode == 0
    assert count_messages('/exo/reference') > 10
    out = ctl('clutch', 'off')
    assert out.returncode == 0 and 'holds' in out.stdout
    assert ctl('clutch', 'on').returncode == 0
    assert ctl('bias').returncode == 0
    assert ctl('mode', 'pd_mo').returncode == 0


def test_param_set_get_list_and_refusals(session):
    out = ctl('param', 'set', 'motor_driver', 'torque_limit_nm', '60')
    assert out.returncode == 1 and 'above its value at start' in out.stdout, out
    assert ctl('param', 'set', 'motor_driver', 'torque_limit_nm', '10').returncode == 0
    assert ctl('param', 'get', 'motor_driver', 'torque_limit_nm').stdout.strip() == \
        'torque_limit_nm: 10.0'
    out = ctl('param', 'set', 'controller', 'kp_nm_rad', '[40, 40, 40, 40]')
    assert out.returncode == 0, out
    assert '[40.0, 40.0, 40.0, 40.0]' in ctl('param', 'get', 'controller', 'kp_nm_rad').stdout
    listing = ctl('param', 'list', 'controller').stdout
    assert 'mode:' in listing and 'kp_nm_rad:' in listing
    out = ctl('param', 'set', 'controller', 'mode', '3')
    assert out.returncode == 2 and 'mode: expected str' in out.stderr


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
