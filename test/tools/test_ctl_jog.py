"""`exo-teleop ctl jog` and `ctl zero` against a recorded mock session: the jog's motion is
read from the mock's truth in the bag, around the jog's start as the controller logged it.

The session holds still (mock arm `idle`, controller mode `zero`): the arm holds the
exoskeleton through the cuffs and the cables' static friction (2 N m in the mock) holds each
joint, so a jog that moves a joint is the only motion there is. 3 N m breaks that friction
either way; 0.5 N m, below it, moves the joint only where the cuffs already pull it near
breaking away, and then its own way."""

import contextlib
import os
import re
import subprocess
import sys
import time

import numpy as np
import pytest
from ros_helpers import output_of, start_logged, wait_for

pytestmark = pytest.mark.realtime  # a session in real time: `make test` runs it alone

CLI = [sys.executable, '-m', 'exo_teleop.tools.cli']
JOG_S = 0.5
SETTLE_S = 2.0  # after a jog: the cuffs pull the joint back until the friction holds it
ELBOW = 3  # joint 4


def ctl(*args):
    return subprocess.run([*CLI, 'ctl', '--timeout', '15', *args], capture_output=True,
                          text=True, timeout=120)


@contextlib.contextmanager
def host_local_session():
    """ctl's Session in this process (it makes the process host-local: undone after)."""
    from exo_teleop.tools.ctl_cmd import Session
    saved = dict(os.environ)
    session = Session(timeout_s=15.0)
    try:
        yield session
    finally:
        session.close()
        os.environ.clear()
        os.environ.update(saved)


def jog_starts(log: str) -> list[tuple[float, float]]:
    """(wall time [s], torque [N m]) of each jog the controller started, from its log."""
    return [(float(m.group(1)), float(m.group(2))) for m in re.finditer(
        r'\[(\d+\.\d+)\] \[controller\]: jog elbow: (\S+) N m', log)]


def truth_elbow(bag) -> tuple[np.ndarray, np.ndarray]:
    """(stamps [s], elbow position [rad]) of the mock's truth."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from exo_teleop.bag.reader import read_messages
    t, q = [], []
    for m in read_messages(str(bag)):
        if m.topic == '/mock/truth/joint_states':
            msg = deserialize_message(m.data, JointState)
            t.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
            q.append(msg.position[ELBOW])
    return np.array(t), np.array(q)


def moved(t, q, start_s: float) -> float:
    """The elbow's position at the jog's end minus just before it [rad] (truth at 100 Hz)."""
    before = q[(t > start_s - 0.1) & (t <= start_s)]
    after = q[(t > start_s + JOG_S) & (t <= start_s + JOG_S + 0.1)]
    assert len(before) and len(after), (start_s, t.min(), t.max())
    return float(after.mean() - before.mean())


def test_a_jog_moves_its_joint_its_way_and_one_above_the_limit_is_refused(tmp_path, capsys):
    logs, bag = tmp_path / 'logs', tmp_path / 'bag'
    proc = start_logged([*CLI, 'bringup', '--duration', '90', '--record', str(bag),
                         '--log-dir', str(logs), '--set', 'mock_hardware.scenario=idle'],
                        tmp_path / 'bringup.out')
    try:
        assert wait_for(lambda: 'motors enabled' in output_of(proc) or
                        proc.poll() is not None, 90.0, 0.1), output_of(proc)[-3000:]
        # ctl's own Session in this process (one start-up, not one per command; the path
        # the command line takes after parsing), and the command line for the refusal
        with host_local_session() as session:
            from exo_teleop.tools.ctl_cmd import dispatch
            from exo_teleop.tools.ctl_jog import jog
            assert dispatch(session, 'mode', ['zero']) == 0
            time.sleep(1.0)
            codes = []
            for torque in (3.0, -3.0, 0.5):
                codes.append(jog(session, 'elbow', torque, JOG_S))
                time.sleep(SETTLE_S)
            zero = dispatch(session, 'zero', [])  # the motors are enabled: refused
            capsys.readouterr()
            refused = jog(session, 'elbow', 30.0, 1.0)  # `ctl jog 4 --torque 30 --for 1`
            refusal = capsys.readouterr().out
        time.sleep(1.0)
    finally:
        proc.terminate()
        proc.wait(timeout=60)
    assert codes == [0, 0, 0] and zero == 1, (codes, zero)
    assert refused == 1 and 'above motor_driver.torque_limit_nm 20 N m' in refusal, refusal
    starts = jog_starts((logs / 'compose.log').read_text())
    assert [torque for _, torque in starts] == [3.0, -3.0, 0.5], starts  # not the refused one
    t, q = truth_elbow(bag)
    (up_s, _), (down_s, _), (weak_s, _) = starts
    assert moved(t, q, up_s) > 0.005, moved(t, q, up_s)  # ~0.02 rad: against the cuffs
    assert moved(t, q, down_s) < -0.005, moved(t, q, down_s)
    # 0.5 N m, below the friction, after the -3 N m one: the cuffs pull the joint back
    # towards the arm (positive) and friction holds it near breaking away; the jog tips it
    # over or not, but never the wrong way
    assert moved(t, q, weak_s) > -0.0005, moved(t, q, weak_s)
    quiet = (t > up_s - 1.0) & (t <= up_s)
    assert np.ptp(q[quiet]) < 0.001, np.ptp(q[quiet])  # before: nothing else moved it
    settled = (t > weak_s - 0.5) & (t <= weak_s)
    assert np.ptp(q[settled]) < 0.001, np.ptp(q[settled])  # and before the weak one


def test_bad_jogs_are_refused_before_any_session():
    out = ctl('jog', '5', '--torque', '1', '--for', '0.5')
    assert out.returncode == 2 and 'JOINT must be 1-4' in out.stderr, out
    out = ctl('jog', '4', '--torque', '1', '--for', '3')
    assert out.returncode == 2 and '--for must be in (0, 2] s' in out.stderr, out
    out = ctl('jog', '4', '--for', '0.5')
    assert out.returncode == 2 and 'usage' in out.stderr, out
