"""Eq. (4): sensor wrenches in their own frames -> joint torque, against the reference model."""

import numpy as np
from reference_model import POINTS, link_frames, point_jacobian, random_q

from exo_teleop.core.model import ExoModel


def expected_torque(q, wrenches):
    """J^T (R w) per sensor, with the test's own kinematics (sensor axes = link axes)."""
    frames = link_frames(q)
    tau = np.zeros(4)
    for name, w in wrenches.items():
        link, xyz = POINTS[name]
        R = frames[link][:3, :3]
        J = point_jacobian(q, link, xyz)
        tau += J[:3].T @ (R @ w[:3]) + J[3:].T @ (R @ w[3:])
    return tau


def test_sensor_torque_matches_hand_computed_kinematics(rng):
    state = ExoModel().state()
    for q in random_q(rng, 5):
        w_elbow, w_hand = rng.normal(0.0, 10.0, 6), rng.normal(0.0, 10.0, 6)
        state.update(q, np.zeros(4))
        got = state.sensor_torque(w_elbow, w_hand)
        want = expected_torque(q, {'elbow_ft': w_elbow, 'hand_ft': w_hand})
        np.testing.assert_allclose(got, want, atol=1e-9)


def test_pure_force_torque_is_the_virtual_work_of_the_point(rng):
    """tau_i = f_base . dp/dq_i (finite differences of the hand_ft point)."""
    exo = ExoModel()
    state = exo.state()
    q = random_q(rng, 1)[0]
    f_sensor = np.array([3.0, -2.0, 5.0, 0.0, 0.0, 0.0])
    state.update(q, np.zeros(4))
    R = state.frame_pose('hand_ft')[:3, :3]
    tau = state.sensor_torque(np.zeros(6), f_sensor)
    h = 1e-6
    for i in range(4):
        dq = np.zeros(4)
        dq[i] = h
        p_plus = exo.state().update(q + dq, np.zeros(4)).frame_pose('hand_ft')[:3, 3]
        p_minus = exo.state().update(q - dq, np.zeros(4)).frame_pose('hand_ft')[:3, 3]
        assert abs(tau[i] - (R @ f_sensor[:3]) @ (p_plus - p_minus) / (2 * h)) < 1e-6
