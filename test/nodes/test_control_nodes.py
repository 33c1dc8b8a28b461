"""controller, admittance and momentum_observer in-process: callbacks fed messages directly.

Expected values come from the test's own model (reference_model) and hand-integrated
dynamics, not from core/.
"""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rclpy.parameter import Parameter
from reference_model import POINTS, gravity_torque, link_frames, point_jacobian

from exo_teleop.nodes.admittance import AdmittanceNode
from exo_teleop.nodes.common import ParameterError, joint_state
from exo_teleop.nodes.controller import ControllerNode
from exo_teleop.nodes.momentum_observer import MomentumObserverNode

NAMES = ['shoulder_1', 'shoulder_2', 'shoulder_3', 'elbow']
Q = np.array([0.1, 0.4, -0.2, 0.9])
QD = np.array([0.05, -0.1, 0.2, 0.0])


def stamp(t_s: float) -> Time:
    return Time(sec=int(1000 + t_s), nanosec=int(round((t_s % 1.0) * 1e9)) % 1_000_000_000)


def capture(node, attribute: str) -> list:
    """Replace a publisher's publish() by a list append."""
    sent = []
    getattr(node, attribute).publish = sent.append
    return sent


def make(cls, **params):
    return cls(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def set_param(node, name, value):
    return node.set_parameters([Parameter(name, value=value)])[0]


# -- controller -----------------------------------------------------------------------------
@pytest.fixture
def controller(ros):
    node = make(ControllerNode, mode='pd', kp_nm_rad=[50.0] * 4, kd_nm_s_rad=[20.0] * 4,
                blend_s=0.0, reference_timeout_s=5.0, friction_timeout_s=5.0)
    node.sent = capture(node, 'command_pub')
    yield node
    node.destroy_node()


def pd_expected(q_ref, qd_ref):
    return 50.0 * (q_ref - Q) + 20.0 * (qd_ref - QD) + gravity_torque(Q)


def feed(node, k, q=Q, qd=QD):
    node._on_joint_state(joint_state(stamp(0.001 * k), q, qd, [0.0] * 4))
    return np.array(node.sent[-1].effort)


def test_controller_pd_plus_gravity(controller):
    q_ref, qd_ref = Q + [0.02, -0.01, 0.03, 0.0], np.array([0.1, 0.0, -0.1, 0.2])
    controller._on_reference(joint_state(stamp(0.0), q_ref, qd_ref))
    np.testing.assert_allclose(feed(controller, 1), pd_expected(q_ref, qd_ref), atol=1e-9)
    assert controller.sent[-1].header.stamp == stamp(0.001)  # answers that sample
    assert list(controller.sent[-1].name) == NAMES


def test_controller_rejects_bad_references_and_keeps_the_last_good_one(controller):
    q_ref = Q + 0.05
    controller._on_reference(joint_state(stamp(0.0), q_ref, [0.0] * 4))
    good = feed(controller, 1)
    bad = [joint_state(stamp(0.0), [math.nan, 0, 0, 0], [0.0] * 4),
           joint_state(stamp(0.0), q_ref, [0.0] * 4, joints=['a', 'b', 'c', 'd']),
           joint_state(stamp(0.0), [0.1, 0.2], [0.0, 0.0], joints=NAMES[:2])]
    for msg in bad:
        controller._on_reference(msg)
    assert controller.inputs['reference'].rejected == 3
    out = feed(controller, 2)
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(out, good, atol=1e-9)


def test_controller_mode_switch_is_bumpless(controller):
    assert set_param(controller, 'blend_s', 0.2).successful
    moving = QD + [0.0, 0.0, 0.0, 0.1]  # every joint's reference moving: pd_mo's whole
    controller._on_reference(joint_state(stamp(0.0), Q, moving))  # feed-forward applies
    friction = np.array([3.0, -2.0, 2.5, 4.0])
    controller._on_effort('friction', joint_state(stamp(0.0), effort=friction))
    before = feed(controller, 1)
    assert set_param(controller, 'mode', 'pd_mo').successful
    outputs = [before] + [feed(controller, k) for k in range(2, 400)]
    steps = np.abs(np.diff(outputs, axis=0)).max()
    assert steps < 1.0  # N m per step
    assert steps == pytest.approx(4.0 * 0.001 / 0.2, rel=0.05)  # the 4 N m offset, faded
    np.testing.assert_allclose(outputs[-1], before + friction, atol=1e-9)  # then all of it


def test_controller_without_reference_fades_to_zero(controller):
    assert set_param(controller, 'reference_timeout_s', 0.05).successful
    controller._on_reference(joint_state(stamp(0.0), Q + 0.1, QD))
    assert np.abs(feed(controller, 1)).max() > 1.0
    controller.inputs['reference'].age.age_s = 1.0  # as if it stopped a second ago
    assert set_param(controller, 'blend_s', 0.1).successful
    outputs = [feed(controller, k) for k in range(2, 200)]
    assert np.abs(np.diff(outputs, axis=0)).max() < 1.0
    np.testing.assert_allclose(outputs[-1], 0.0, atol=1e-12)


def test_a_stall_of_the_controller_alone_does_not_age_its_reference(controller, monkeypatch):
    """Freshness in on-schedule time (core.safety.OnScheduleAge): a 200 ms stall of the
    controller's host adds 1/4 of the 50 ms timeout; a reference that really stopped is
    dropped after 50 ms of on-schedule time: 12.5 ms + 38 samples of 1 ms."""
    clock = {'t': 100.0}
    monkeypatch.setattr(type(controller), 'now_s', lambda node: clock['t'])
    assert set_param(controller, 'reference_timeout_s', 0.05).successful
    controller._on_reference(joint_state(stamp(0.0), Q + 0.1, QD))
    clock['t'] += 0.2
    feed(controller, 1)
    assert controller.active_source == 'pd'
    dropped_at = None
    for k in range(2, 100):
        clock['t'] += 0.001
        feed(controller, k)
        if controller.active_source == 'none':
            dropped_at = k
            break
    assert dropped_at == 39


def test_controller_zero_mode_adds_only_feedback(controller):
    assert set_param(controller, 'mode', 'zero').successful
    assert set_param(controller, 'blend_s', 0.0).successful
    controller._on_effort('feedback', joint_state(stamp(0.0), effort=[1.0, 0.0, -1.0, 0.5]))
    np.testing.assert_allclose(feed(controller, 1), [1.0, 0.0, -1.0, 0.5])


@pytest.mark.parametrize('name, value, words', [
    ('mode', 'fast', 'mode'), ('kp_nm_rad', [1.0, 2.0], 'kp_nm_rad'),
    ('kd_nm_s_rad', [-1.0] * 4, 'kd_nm_s_rad'), ('torque_limit_nm', -5.0, 'torque_limit_nm'),
    ('rbf.n_centres', 10, 'rbf.n_centres')])
def test_controller_refuses_bad_changes_with_a_reason(controller, name, value, words):
    result = set_param(controller, name, value)
    assert not result.successful
    assert words in result.reason or 'read-only' in result.reason or 'range' in result.reason


def test_controller_refuses_a_bad_mode_at_start(ros):
    with pytest.raises(ParameterError, match='mode'):
        make(ControllerNode, mode='fast')


# -- admittance -----------------------------------------------------------------------------
@pytest.fixture
def admittance(ros):
    node = make(AdmittanceNode, inertia_kgm2=[0.2] * 4, damping_nm_s_rad=[1.0] * 4,
                stiffness_nm_rad=[0.0] * 4)
    node.sent = capture(node, 'ref_pub')
    yield node
    node.destroy_node()


def test_admittance_follows_the_mass_damper_from_the_measured_posture(admittance):
    admittance._on_joint_state(joint_state(stamp(0.0), Q, QD, [0.0] * 4))  # enables here
    tau = np.array([0.1, -0.05, 0.08, 0.0])  # small: stays under the 1 rad/s speed limit
    dt, n = 0.001, 500
    for k in range(n + 1):
        admittance._on_external(joint_state(stamp(k * dt), effort=tau))
    t = n * dt
    # 0.2 q'' + 1.0 q' = tau from rest: q' = tau (1 - e^{-5t}), q = tau (t - (1 - e^{-5t})/5)
    qd_want = tau * (1.0 - math.exp(-5.0 * t))
    q_want = Q + tau * (t - (1.0 - math.exp(-5.0 * t)) / 5.0)
    last = admittance.sent[-1]
    np.testing.assert_allclose(last.velocity, qd_want, atol=2e-4)
    np.testing.assert_allclose(last.position, q_want, atol=2e-4)


def test_admittance_disable_stops_the_reference_and_enable_needs_a_posture(ros):
    node = make(AdmittanceNode, enable_on_start=False)
    node.sent = capture(node, 'ref_pub')
    with pytest.raises(RuntimeError, match='joint_states'):
        node.enable()
    node._on_joint_state(joint_state(stamp(0.0), Q, QD, [0.0] * 4))
    node._on_external(joint_state(stamp(0.001), effort=[1.0] * 4))
    assert node.sent == []  # not enabled
    node.enable()
    node._on_external(joint_state(stamp(0.002), effort=[1.0] * 4))
    assert len(node.sent) == 1
    node._on_disable(None, type('R', (), {})())
    node._on_external(joint_state(stamp(0.003), effort=[1.0] * 4))
    assert len(node.sent) == 1
    node.destroy_node()


@pytest.mark.parametrize('name, value', [('inertia_kgm2', [0.2, 0.0, 0.2, 0.2]),
                                         ('damping_nm_s_rad', [-1.0] * 4),
                                         ('stiffness_nm_rad', [1.0, 1.0, 1.0])])
def test_admittance_refuses_non_positive_model(admittance, name, value):
    result = set_param(admittance, name, value)
    assert not result.successful and name in result.reason


def test_admittance_refuses_zero_inertia_at_start(ros):
    with pytest.raises(ParameterError, match='inertia_kgm2'):
        make(AdmittanceNode, inertia_kgm2=[0.0] * 4)


# -- momentum observer ----------------------------------------------------------------------
def wrench(frame, values):
    msg = WrenchStamped()
    msg.header.frame_id = frame
    f, m = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, m.x, m.y, m.z = (float(v) for v in values)
    return msg


def test_observer_external_torque_from_sensor_frames(ros):
    node = make(MomentumObserverNode, wrench_timeout_s=5.0)  # a host stall is not staleness
    ext = capture(node, 'pub_ext')
    capture(node, 'pub_r')
    capture(node, 'pub_fric')
    w_e, w_h = np.array([2.0, -1.0, 4.0, 0.1, 0.0, -0.2]), np.array([-3.0, 0.5, 1.0, 0, 0, 0])
    node._on_wrench('elbow', wrench('elbow_ft', w_e))
    node._on_wrench('hand', wrench('hand_ft', w_h))
    node._on_joint_state(joint_state(stamp(0.0), Q, QD, [0.0] * 4))
    frames = link_frames(Q)
    want = np.zeros(4)
    for name, w in (('elbow_ft', w_e), ('hand_ft', w_h)):
        link, xyz = POINTS[name]
        R, J = frames[link][:3, :3], point_jacobian(Q, link, xyz)
        want += J[:3].T @ (R @ w[:3]) + J[3:].T @ (R @ w[3:])
    np.testing.assert_allclose(ext[-1].effort, want, atol=1e-9)
    # wrong frame and NaN are rejected and counted; a stale sensor stops the F/T outputs
    node._on_wrench('hand', wrench('exo_base', w_h))
    node._on_wrench('elbow', wrench('elbow_ft', [math.nan] * 6))
    assert node.counts['rejected_wrenches'] == 2
    node.wrench_age['hand'].age_s = 10.0  # as if it stopped 10 s ago
    node._on_joint_state(joint_state(stamp(0.001), Q, QD, [0.0] * 4))
    assert len(ext) == 1 and node.counts['stale_samples'] == 1
    node.destroy_node()


def test_observer_residual_tracks_a_constant_disturbance(ros):
    """Held still by tau_m = g - d: the residual converges to d with the K_I time constant."""
    node = make(MomentumObserverNode, armature_kgm2=[0.0] * 4, gain_per_s=[15.0] * 4)
    r_sent = capture(node, 'pub_r')
    capture(node, 'pub_ext')
    capture(node, 'pub_fric')
    d = np.array([1.0, -2.0, 0.5, 0.3])
    effort = gravity_torque(Q) - d  # motor torque that, with d, balances gravity at rest
    for k in range(400):
        node._on_joint_state(joint_state(stamp(0.001 * k), Q, [0.0] * 4, effort))
    t = 0.399
    np.testing.assert_allclose(r_sent[-1].effort, d * (1.0 - math.exp(-15.0 * t)), rtol=0.02)
    node.destroy_node()


def test_observer_timeouts_change_at_run_time_within_their_range(ros):
    node = make(MomentumObserverNode)
    assert set_param(node, 'wrench_timeout_s', 0.2).successful
    assert node.wrench_timeout_s == 0.2
    result = set_param(node, 'wrench_timeout_s', -1.0)
    assert not result.successful and node.wrench_timeout_s == 0.2
    assert not set_param(node, 'gain_per_s', [1.0] * 4).successful  # read-only
    node.destroy_node()


def jog(node, joint, torque_nm, for_s):
    return node.set_parameters([Parameter('jog_joint', value=joint),
                                Parameter('jog_torque_nm', value=torque_nm),
                                Parameter('jog_for_s', value=for_s)])


def test_a_jog_adds_its_torque_on_its_joint_for_its_time_then_stops(controller, monkeypatch):
    clock = {'t': 100.0}
    monkeypatch.setattr(controller, 'now_s', lambda: clock['t'])
    assert set_param(controller, 'mode', 'zero').successful
    assert all(r.successful for r in jog(controller, 'elbow', 0.5, 0.5))
    np.testing.assert_allclose(feed(controller, 1), [0.0, 0.0, 0.0, 0.5])
    clock['t'] = 100.49
    np.testing.assert_allclose(feed(controller, 2), [0.0, 0.0, 0.0, 0.5])
    clock['t'] = 100.51  # over: it stops by itself
    np.testing.assert_allclose(feed(controller, 3), [0.0, 0.0, 0.0, 0.0])
    assert all(r.successful for r in jog(controller, 'shoulder_2', -1.0, 0.1))
    np.testing.assert_allclose(feed(controller, 4), [0.0, -1.0, 0.0, 0.0])


@pytest.mark.parametrize('joint, torque_nm, for_s, words', [
    ('elbow', 30.0, 1.0, 'above the torque limit torque_limit_nm 20 N m'),
    ('elbow', 0.5, 3.0, 'jog_for_s: must be in (0, 2] s'),
    ('knee', 0.5, 0.5, "jog_joint: 'knee' is not a joint")])
def test_a_jog_beyond_its_bounds_is_refused_naming_the_bound(controller, joint, torque_nm,
                                                            for_s, words):
    results = jog(controller, joint, torque_nm, for_s)
    assert not results[-1].successful and words in results[-1].reason, results[-1].reason
    assert set_param(controller, 'mode', 'zero').successful
    np.testing.assert_allclose(feed(controller, 1), [0.0] * 4)  # no torque from it
