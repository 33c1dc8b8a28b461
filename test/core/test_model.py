"""Model terms against the independent implementation in test/reference_model.py."""

import numpy as np
import pytest
import reference_model as ref

from exo_teleop.core.model import ExoModel, ModelParams, check_link_inertia
from exo_teleop.core.tables import LINK_NAMES


@pytest.fixture(scope='module')
def exo():
    return ExoModel()


@pytest.fixture
def state(exo):
    return exo.state()


def test_forward_kinematics_matches_dh_product(state, rng):
    """Every link frame and point frame equals the product of D-H transforms."""
    for q in ref.random_q(rng, 20):
        state.update(q, np.zeros(4))
        for name, T in zip(LINK_NAMES, ref.link_frames(q), strict=True):
            np.testing.assert_allclose(state.frame_pose(name), T, atol=1e-12)
        for name in ref.POINTS:
            np.testing.assert_allclose(state.frame_pose(name)[:3, 3], ref.point(q, name),
                                       atol=1e-12)


def test_mass_matrix_symmetric_positive_definite_and_equal_to_reference(state, rng):
    for q in ref.random_q(rng, 20):
        M = state.update(q, np.zeros(4)).M
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M)[0] > 0.0
        np.testing.assert_allclose(M, ref.mass_matrix(q), atol=1e-9)


def test_armature_adds_to_the_diagonal(rng):
    armature = np.array([0.05, 0.04, 0.03, 0.02])
    state = ExoModel(ModelParams(armature_kgm2=tuple(armature))).state()
    q = ref.random_q(rng)[0]
    np.testing.assert_allclose(state.update(q, np.zeros(4)).M, ref.mass_matrix(q, armature),
                               atol=1e-9)


def test_gravity_is_gradient_of_potential_energy(state, rng):
    h = 1e-6
    for q in ref.random_q(rng, 10):
        g = state.update(q, np.zeros(4)).g
        grad = np.array([(ref.potential_energy(q + h * e) - ref.potential_energy(q - h * e))
                         / (2 * h) for e in np.eye(4)])
        np.testing.assert_allclose(g, grad, atol=1e-8)
        np.testing.assert_allclose(g, ref.gravity_torque(q), atol=1e-9)


def test_gravity_parameter_changes_direction():
    state = ExoModel(ModelParams(gravity_m_s2=(0.0, 0.0, 9.81))).state()
    q = np.array([0.1, 0.5, 0.2, 0.9])
    np.testing.assert_allclose(state.update(q, np.zeros(4)).g, -ref.gravity_torque(q),
                               atol=1e-9)


def test_coriolis_vector_matches_christoffel_reference(state, rng):
    for q in ref.random_q(rng, 10):
        qd = rng.uniform(-1, 1, 4)
        state.update(q, qd)
        np.testing.assert_allclose(state.Cqd, ref.coriolis_vector(q, qd), atol=1e-9)


def test_mdot_minus_2c_is_skew_symmetric(state, rng):
    h = 1e-6
    for q in ref.random_q(rng, 10):
        qd = rng.uniform(-1, 1, 4)
        Mdot = (ref.mass_matrix(q + h * qd) - ref.mass_matrix(q - h * qd)) / (2 * h)
        N = Mdot - 2 * state.update(q, qd).C
        np.testing.assert_allclose(N, -N.T, atol=1e-8)


def test_sensor_jacobians_give_point_velocity(state, rng):
    h = 1e-6
    for q in ref.random_q(rng, 10):
        qd = rng.uniform(-1, 1, 4)
        state.update(q, qd)
        for name, J in (('elbow_ft', state.J_elbow), ('hand_ft', state.J_hand)):
            v_fd = (ref.point(q + h * qd, name) - ref.point(q - h * qd, name)) / (2 * h)
            np.testing.assert_allclose(J[:3] @ qd, v_fd, atol=1e-8)
            link, xyz = ref.POINTS[name]
            np.testing.assert_allclose(J, ref.point_jacobian(q, link, xyz), atol=1e-12)


def test_kinematics_alone_gives_the_same_points_and_jacobians(state, rng):
    """update_kinematics (no dynamics: the simulated arm's cuff points) refreshes the sensor
    positions, J_elbow, J_hand and J_lin, checked against the reference model."""
    for q in ref.random_q(rng, 10):
        state.update(q + 0.3, np.zeros(4))  # stale terms from another posture
        state.update_kinematics(q)
        for name, J, p in (('elbow_ft', state.J_elbow, state.p_elbow),
                           ('hand_ft', state.J_hand, state.p_hand)):
            link, xyz = ref.POINTS[name]
            np.testing.assert_allclose(J, ref.point_jacobian(q, link, xyz), atol=1e-12)
            np.testing.assert_allclose(p, ref.point(q, name), atol=1e-12)
        np.testing.assert_allclose(state.J_lin, np.vstack([state.J_elbow[:3], state.J_hand[:3]]),
                                   atol=0.0)


def test_virtual_work_of_jacobian_transpose(state, rng):
    """tau = J^T f does the same work on dq as f does on the point displacement + rotation."""
    h = 1e-7
    for q in ref.random_q(rng, 10):
        state.update(q, np.zeros(4))
        force, moment = rng.normal(size=3), rng.normal(size=3)
        tau = state.J_hand.T @ np.concatenate([force, moment])
        dq = h * rng.normal(size=4)
        dp = ref.point(q + dq, 'hand_ft') - ref.point(q, 'hand_ft')
        R0 = ref.link_frames(q)[3][:3, :3]
        R1 = ref.link_frames(q + dq)[3][:3, :3]
        dR = R1 @ R0.T
        dtheta = 0.5 * np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])
        assert tau @ dq == pytest.approx(force @ dp + moment @ dtheta, rel=1e-5, abs=1e-15)


def test_sensor_placement_is_a_parameter(rng):
    state = ExoModel(ModelParams(hand_ft_xyz_m=(0.2, 0.01, -0.02))).state()
    q = ref.random_q(rng)[0]
    state.update(q, np.zeros(4))
    T = ref.link_frames(q)[3]
    np.testing.assert_allclose(state.p_hand, T[:3, :3] @ [0.2, 0.01, -0.02] + T[:3, 3],
                               atol=1e-12)


def test_consistency_check_flags_link_1_of_the_tables(exo):
    """Table III's I_1: principal moment 29e-3 > 0.66e-3 + 3.14e-3 (hand-computed)."""
    assert [v.link for v in exo.violations] == ['link_1']
    assert 'triangle inequality' in exo.violations[0].problem


def test_consistency_check_catches_each_kind_of_problem():
    assert check_link_inertia('a', 1.0, np.diag([1.0, 1.0, 1.0])) == []
    assert check_link_inertia('lamina', 1.0, np.diag([1.0, 2.0, 3.0])) == []
    problems = [v.problem for v in check_link_inertia('b', 0.0, np.diag([1.0, -1.0, 1.0]))]
    assert any('mass' in p for p in problems)
    assert any('positive definite' in p for p in problems)
    assert any('symmetric' in p.problem
               for p in check_link_inertia('c', 1.0, [[1, 0.1, 0], [0, 1, 0], [0, 0, 1]]))


def test_bad_parameters_raise_value_error_naming_them():
    with pytest.raises(ValueError, match='gravity_m_s2'):
        ModelParams(gravity_m_s2=(0.0, 0.0))
    with pytest.raises(ValueError, match='armature_kgm2'):
        ModelParams(armature_kgm2=(0.1, -0.1, 0.0, 0.0))
    with pytest.raises(ValueError, match='hand_xyz_m'):
        ModelParams(hand_xyz_m=(0.0, float('nan'), 0.0))
