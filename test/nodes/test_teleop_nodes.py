"""teleop_bridge and remote_sim in-process: callbacks fed directly, expected values computed
with the test's own kinematics (reference_model)."""

import math
import os

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.parameter import Parameter
from reference_model import link_frames, point, point_jacobian
from std_srvs.srv import SetBool

from exo_teleop.nodes import remote_sim as remote_module
from exo_teleop.nodes import teleop_bridge as bridge_module
from exo_teleop.nodes.common import ParameterError, joint_state
from exo_teleop.nodes.remote_sim import RemoteSim
from exo_teleop.nodes.teleop_bridge import TeleopBridge

Q = np.array([0.1, 0.4, -0.2, 0.9])
HAND = (3, np.array([0.30, 0.0, 0.0]))  # link_4, xyz (config/exo_tables.yaml)


def stamp(t_s: float) -> Time:
    return Time(sec=int(1000 + t_s), nanosec=int(round((t_s % 1.0) * 1e9)) % 1_000_000_000)


def make(cls, **params):
    if cls is TeleopBridge:  # the follower is on this graph (no teleop_link process)
        params.setdefault('remote', 'graph')
    return cls(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def capture(node, *names):
    sent = {}
    for name in names:
        sent[name] = []
        node.pubs[name].publish = sent[name].append
    return sent


def wrench_msg(force, frame='tool', moment=(0.0, 0.0, 0.0)):
    msg = WrenchStamped()
    msg.header.frame_id = frame
    f, m = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z = (float(v) for v in force)
    m.x, m.y, m.z = (float(v) for v in moment)
    return msg


class Clock:
    """The nodes' clock (TopicNode.now_s): link freshness on the samples' clock, not the
    host's (a 100 ms host stall must not look like a lost link)."""

    def __init__(self):
        self.t = 100.0


CLOCK = Clock()


@pytest.fixture(autouse=True)
def clock(monkeypatch):
    CLOCK.t = 100.0
    monkeypatch.setattr(bridge_module.TeleopBridge, 'now_s', lambda node: CLOCK.t)
    monkeypatch.setattr(remote_module.RemoteSim, 'now_s', lambda node: CLOCK.t)
    return CLOCK


@pytest.fixture
def bridge(ros):
    node = make(TeleopBridge, passivity=False, force_scale=0.5, leader_rate_hz=0.0,
                feedback_torque_limit_nm=20.0, follower_rotation_rpy=[0.0, 0.0, math.pi / 2])
    node.sent = capture(node, 'joints', 'pose', 'torque', 'passivity')
    yield node
    node.destroy_node()


def test_leader_outputs_at_leader_rate_hz_and_the_feedback_at_every_sample(ros):
    node = make(TeleopBridge, leader_rate_hz=250.0)
    sent = capture(node, 'joints', 'pose', 'torque', 'passivity')
    rng = np.random.default_rng(3)
    # 1 kHz samples with +-0.2 ms of stamp jitter, then a 20 ms gap, then 1 kHz again
    times = [1.0 + 0.001 * k + rng.uniform(-2e-4, 2e-4) for k in range(40)]
    times += [1.060 + 0.001 * k for k in range(12)]
    times += [0.500 + 0.001 * k for k in range(5)]  # the clock jumps back (a restarted sim)
    leader_at = []
    for t in times:
        CLOCK.t = 100.0 + t
        before = len(sent['pose'])
        node._on_joint_state(joint_state(stamp(t), Q, [0.0] * 4, [0.0] * 4))
        if len(sent['pose']) > before:
            leader_at.append(round((t - 1.0) * 1e3))
    assert len(sent['torque']) == len(times)  # the haptic feedback: every sample
    assert len(sent['joints']) == len(sent['pose'])
    # every 4th sample (4 ms), and right away after the gap, then every 4th again; right
    # away after the jump back too
    assert leader_at == list(range(0, 40, 4)) + [60, 64, 68] + [-500, -496]
    node.destroy_node()


def feed(node, k, q=Q, qd=(0.0,) * 4):
    """Joint state sample k (1 ms apart, the clock moves with it)."""
    CLOCK.t = 100.0 + 0.001 * k
    node._on_joint_state(joint_state(stamp(0.001 * k), q, qd, [0.0] * 4))
    return np.array(node.sent['torque'][-1].effort)


def test_feedback_torque_is_the_hand_jacobian_transpose_of_the_mapped_force(bridge):
    for k in range(600):  # past the 0.5 s fade-in, the follower streaming
        bridge._on_wrench(wrench_msg([4.0, 0.0, -2.0]))
        tau = feed(bridge, k)
    # tool -> exo_base: yaw 90 deg maps tool x to base y
    f_base = np.array([0.0, 4.0, -2.0])
    want = point_jacobian(Q, *HAND)[:3].T @ (0.5 * f_base)
    np.testing.assert_allclose(tau, want, atol=1e-9)


def test_pose_is_the_hand_and_the_clutch_reindexes(bridge):
    feed(bridge, 0)
    pose = bridge.sent['pose'][-1].pose
    p0 = point(Q, 'hand')
    np.testing.assert_allclose([pose.position.x, pose.position.y, pose.position.z], p0,
                               atol=1e-9)
    R = link_frames(Q)[3][:3, :3]  # hand axes = link_4 axes
    w = pose.orientation.w
    assert abs(w) == pytest.approx(0.5 * math.sqrt(1.0 + np.trace(R)), abs=1e-9)  # q ~ -q
    # clutch out: the hand moves, the pose holds; clutch in: no jump, then it follows again
    bridge._on_clutch(SetBool.Request(data=False), SetBool.Response())
    q1 = Q + [0.2, 0.0, 0.0, 0.0]
    feed(bridge, 1, q=q1)
    held = bridge.sent['pose'][-1].pose.position
    np.testing.assert_allclose([held.x, held.y, held.z], p0, atol=1e-9)
    bridge._on_clutch(SetBool.Request(data=True), SetBool.Response())
    feed(bridge, 2, q=q1)
    again = bridge.sent['pose'][-1].pose.position
    np.testing.assert_allclose([again.x, again.y, again.z], p0, atol=1e-9)
    q2 = q1 + [0.0, 0.1, 0.0, 0.0]
    feed(bridge, 3, q=q2)
    moved = bridge.sent['pose'][-1].pose.position
    np.testing.assert_allclose([moved.x, moved.y, moved.z],
                               p0 + point(q2, 'hand') - point(q1, 'hand'), atol=1e-9)


def test_bad_wrenches_are_rejected_and_counted(bridge):
    bridge._on_wrench(wrench_msg([1.0, 0.0, 0.0]))
    before = bridge.wrench.copy()
    bridge._on_wrench(wrench_msg([math.nan, 0.0, 0.0]))
    bridge._on_wrench(wrench_msg([5.0, 0.0, 0.0], frame='world'))
    assert bridge.counts['rejected_wrenches'] == 2
    np.testing.assert_allclose(bridge.wrench, before)


def test_link_loss_fades_the_feedback_out_within_50_ms_and_back_smoothly(bridge):
    for k in range(600):
        bridge._on_wrench(wrench_msg([10.0, 0.0, 0.0]))
        full = feed(bridge, k)
    assert np.abs(full).max() > 0.5
    # the follower goes silent after sample 599: the link counts as lost 0.1 s later
    # (link_timeout_s), and from then the feedback reaches zero within 50 ms
    silent = [feed(bridge, 600 + k) for k in range(200)]
    np.testing.assert_allclose(silent[97], full)  # under 0.1 s: not yet lost
    assert 0.0 < np.abs(silent[140]).max() < np.abs(full).max()  # fading, not a step
    assert np.abs(silent[150]).max() < 1e-9  # zero 50 ms after the loss
    assert bridge.counts['link_losses'] == 1
    # when, by the node's clock (a fault campaign's reference: link_lost_at_s on its
    # diagnostics): the last wrench was heard at 100.598 s (the clock of sample 598), so the
    # link is lost at the first sample more than link_timeout_s (0.1 s) later
    assert len(bridge.lost_at_s) == 1
    assert bridge.lost_at_s[0] == pytest.approx(100.699, abs=0.0011)
    back = []
    for k in range(600):
        bridge._on_wrench(wrench_msg([10.0, 0.0, 0.0]))
        back.append(feed(bridge, 800 + k))
    steps = np.abs(np.diff(back, axis=0)).max()
    assert steps < 0.01 * np.abs(full).max() + 1e-12  # 0.5 s fade: 0.2 % per ms
    np.testing.assert_allclose(back[-1], full, atol=1e-9)


def test_joint_map_renames_and_maps(ros):
    node = make(TeleopBridge, remote_joints=['a', 'b', 'c', 'd'],
                joint_sign=[1.0, -1.0, 1.0, 1.0], joint_scale=[1.0, 1.0, 2.0, 1.0],
                joint_offset_rad=[0.0, 0.0, 0.0, 0.5])
    sent = capture(node, 'joints', 'pose', 'torque', 'passivity')
    node._on_joint_state(joint_state(stamp(0.0), Q, [0.1] * 4, [0.0] * 4))
    msg = sent['joints'][-1]
    assert list(msg.name) == ['a', 'b', 'c', 'd']
    np.testing.assert_allclose(msg.position, [Q[0], -Q[1], 2 * Q[2], Q[3] + 0.5])
    np.testing.assert_allclose(msg.velocity, [0.1, -0.1, 0.2, 0.1])
    node.destroy_node()


def test_bridge_refuses_a_bad_sign_at_start(ros):
    with pytest.raises(ParameterError, match='sign'):
        make(TeleopBridge, joint_sign=[1.0, 0.5, 1.0, 1.0])


def test_passivity_damps_a_port_that_returns_energy(ros):
    """The follower force pushes the hand along its motion: the PO goes negative, alpha acts
    and the energy is dissipated (PO back to >= 0 within the damping cap)."""
    node = make(TeleopBridge, passivity=True, force_scale=1.0, feedback_torque_limit_nm=20.0)
    node.sent = sent = capture(node, 'joints', 'pose', 'torque', 'passivity')
    qd = np.array([0.0, 0.5, 0.0, 0.0])
    v_hand = point_jacobian(Q, *HAND)[:3] @ qd
    for k in range(600):  # a force along the motion
        node._on_wrench(wrench_msg(5.0 * v_hand / np.linalg.norm(v_hand)))
        feed(node, k, qd=qd)
    assert node.pc.energy.e_out > 0.0 and node.pc.energy.e_diss > 0.0
    assert node.pc.po >= -1e-9
    assert sent['passivity'] and len(sent['passivity'][-1].data) == 5
    node.destroy_node()


def test_with_passivity_the_feedback_is_zero_50_ms_after_a_link_loss_too(ros):
    """A force along the hand's motion, faster than the capped damping pays it back: the
    passivity controller owes energy when the follower goes silent. Once the fade has reached
    zero the channel carries nothing, so it neither stores nor owes energy: the torque is
    zero 50 ms after the loss, as without passivity (not the controller's damping, up to
    max_damping times the hand's speed, for as long as the debt lasts)."""
    node = make(TeleopBridge, passivity=True, force_scale=1.0, feedback_torque_limit_nm=20.0)
    node.sent = capture(node, 'joints', 'pose', 'torque', 'passivity')
    qd = np.array([0.0, 0.05, 0.0, 0.0])
    v_hand = point_jacobian(Q, *HAND)[:3] @ qd
    along = 20.0 * v_hand / np.linalg.norm(v_hand)  # 20 N; the cap pays 200 N s/m x |v|
    assert 200.0 * np.linalg.norm(v_hand) < 20.0
    for k in range(600):
        node._on_wrench(wrench_msg(along))
        feed(node, k, qd=qd)
    assert node.pc.po < -1e-3  # owed when the link goes
    silent = [feed(node, 600 + k, qd=qd) for k in range(300)]
    assert np.abs(silent[97]).max() > 0.1  # under 0.1 s: not yet lost
    assert max(np.abs(tau).max() for tau in silent[150:]) == 0.0
    # back: a fresh account (the debt of the old connection is not paid by the new one)
    for k in range(600):
        node._on_wrench(wrench_msg(-along))  # against the motion: the channel takes energy
        back = feed(node, 900 + k, qd=qd)
    np.testing.assert_allclose(back, point_jacobian(Q, *HAND)[:3].T @ (-along), atol=1e-9)
    node.destroy_node()


# -- remote_sim -------------------------------------------------------------------------------
def pose_msg(position):
    msg = PoseStamped()
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in position)
    return msg


def test_remote_sim_delays_and_pushes_back_from_the_wall(ros, clock):
    node = make(RemoteSim, delay_s=0.05, wall_point_m=[0.0, 0.0, 0.30],
                wall_normal=[0.0, 0.0, 1.0], wall_stiffness_n_m=2000.0, rate_hz=500.0)
    sent = []
    node.wrench_pub.publish = sent.append
    node._on_pose(pose_msg([0.1, 0.0, 0.29]))
    clock.t += 0.04
    node._tick()
    assert node.x_ref is None  # not delivered before the delay
    clock.t += 0.02
    node._tick()
    assert node.x_ref is not None and sent == []  # its answer waits 50 ms too
    # the target 2 cm inside the wall: at rest the impedance K d_ref = wall k depth
    node._on_pose(pose_msg([0.1, 0.0, 0.32]))
    for _ in range(1500):
        clock.t += 0.002
        node._tick()
    depth = node.robot.x[2] - 0.30
    # 1000 (0.32 - z) = 2000 (z - 0.30) -> z = 0.30667
    assert depth == pytest.approx(0.02 / 3.0, rel=0.02)
    force = sent[-1].wrench.force
    assert force.z == pytest.approx(-2000.0 * depth, rel=0.05)
    assert sent[-1].header.frame_id == 'tool'
    node._on_pose(pose_msg([math.nan, 0.0, 0.0]))
    assert node.counts['rejected_poses'] == 1
    node.destroy_node()


def stamped_pose(position, stamp_s):
    msg = pose_msg(position)
    msg.header.stamp.sec, nanosec = divmod(round(stamp_s * 1e9), 1_000_000_000)
    msg.header.stamp.nanosec = nanosec
    return msg


def test_remote_sim_holds_a_stalled_pose_and_those_behind_it_in_order(ros, clock):
    """stall_prob 1 for the first pose only (then 0): delay 10 ms + stall 40 ms = due at 50 ms;
    the next pose, queued 2 ms later with no stall, is due at 12 ms but waits behind it (TCP's
    order), and both arrive at 50 ms, the newer last."""
    node = make(RemoteSim, delay_s=0.01, stall_prob=1.0, stall_ms=40.0, rate_hz=1000.0)
    t0 = clock.t
    node._on_pose(stamped_pose([0.1, 0.0, 0.0], 100.000))
    node.stall_prob = 0.0
    clock.t += 0.002
    node._on_pose(stamped_pose([0.1, 0.0, 0.001], 100.002))
    assert [round(due - t0, 6) for due, _, _ in node.incoming] == [0.05, 0.05]
    assert node.counts['held'] == 1
    clock.t = t0 + 0.049
    node._tick()
    assert node.x_ref is None
    clock.t = t0 + 0.0501
    node._tick()
    assert node.x_ref[2] == pytest.approx(0.001)
    # the target's velocity from the poses' stamps (1 mm in 2 ms), not from their arrival
    # together (which would read as 1 mm in one 1 ms cycle)
    assert node.v_ref[2] == pytest.approx(0.5)
    node.destroy_node()


def test_remote_sim_logs_each_stall_of_its_own_cycles_with_its_length(ros, monkeypatch):
    """Cycles 2 ms apart in real time, then one 200 ms late (the host): one stall, logged as
    'stalled 200 ms'; 2 ms and 40 ms gaps are not stalls (STALL_WARN_S 50 ms)."""
    node = make(RemoteSim, rate_hz=500.0)
    wall = iter([10.000, 10.002, 10.004, 10.204, 10.206, 10.246])
    monkeypatch.setattr(remote_module.time, 'monotonic', lambda: next(wall))
    said = []
    logger = type('Logger', (), {'warn': lambda self, text: said.append(text)})()
    monkeypatch.setattr(node, 'get_logger', lambda: logger)
    for _ in range(6):
        node._tick()
    assert node.counts['stalls'] == 1
    assert len(said) == 1 and said[0].startswith('stalled 200 ms'), said
    assert node.cycle_gaps.max_s == pytest.approx(0.2)
    node.destroy_node()


@pytest.mark.skipif(os.geteuid() != 0, reason='SCHED_FIFO needs root (CAP_SYS_NICE) here')
@pytest.mark.parametrize('priority', [30, 0])
def test_the_link_process_runs_at_link_priority(ros, priority):
    """The link relays the haptic feedback: its process (read back from the kernel) runs
    SCHED_FIFO link_priority, or normal scheduling with 0."""
    node = make(TeleopBridge, remote='link', remote_discovery_range='LOCALHOST',
                remote_domain_id=int(os.environ['ROS_DOMAIN_ID']) % 200 + 1,
                link_priority=priority)
    try:
        pid = node.link.child.pid
        policy = os.sched_getscheduler(pid)
        assert policy == (os.SCHED_FIFO if priority else os.SCHED_OTHER), policy
        assert os.sched_getparam(pid).sched_priority == priority
    finally:
        node.close()
        node.destroy_node()
