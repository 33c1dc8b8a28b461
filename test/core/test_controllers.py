"""Controllers: hand-computed PD torques, RBF basis and update law, bounds, validation."""

import numpy as np
import pytest

from exo_teleop.core.controllers import (
    PDController,
    PDParams,
    RBFController,
    RBFParams,
    make_controller,
)

G = np.array([0.0, -0.87, -0.05, -0.05])


def test_pd_gravity_hand_computed():
    c = make_controller('pd')
    q = np.array([0.0, 0.3, 0.0, 0.6])
    tau = c.step(q, np.zeros(4), q + [0.1, -0.02, 0.0, 0.05], [0.0, 0.1, -0.2, 0.0], G,
                 np.ones(4), 0.001)
    np.testing.assert_allclose(tau, [5.0, -1.0 + 2.0 - 0.87, -4.0 - 0.05, 2.5 - 0.05])


def test_pd_mo_adds_the_friction_estimate_while_the_reference_moves():
    q = np.zeros(4)
    qd_ref = np.array([0.5, -0.2, 0.01, 1.0])  # at or above friction_ff_speed_rad_s (0.01)
    tau_f_hat = np.array([1.0, -2.0, 0.5, 0.0])
    pd = make_controller('pd').step(q, q, q, qd_ref, G, tau_f_hat, 0.001).copy()
    pd_mo = make_controller('pd_mo').step(q, q, q, qd_ref, G, tau_f_hat, 0.001)
    np.testing.assert_allclose(pd_mo - pd, tau_f_hat)


def test_pd_mo_fades_the_friction_estimate_out_with_the_reference_speed():
    """|q_ref'| / 0.02 rad/s of the estimate, at most all of it: at rest none (the static
    friction then balances the PD term, and feeding it forward would hunt), 0.005 rad/s a
    quarter, 0.03 all of it; 0 rad/s as the speed feeds it all always (the paper's law)."""
    q = np.zeros(4)
    qd_ref = np.array([0.0, -0.005, 0.01, 0.03])
    tau_f_hat = np.array([1.0, -2.0, 0.5, 4.0])
    params = PDParams(friction_ff_speed_rad_s=0.02)
    pd = PDController(params).step(q, q, q, qd_ref, G, tau_f_hat, 0.001).copy()
    pd_mo = PDController(params, friction_feedforward=True).step(q, q, q, qd_ref, G,
                                                                 tau_f_hat, 0.001)
    np.testing.assert_allclose(pd_mo - pd, [0.0, -0.5, 0.25, 4.0])
    always = PDController(PDParams(friction_ff_speed_rad_s=0.0), friction_feedforward=True)
    pd_always = PDController(PDParams(friction_ff_speed_rad_s=0.0))
    np.testing.assert_allclose(always.step(q, q, q, q, G, tau_f_hat, 0.001)
                               - pd_always.step(q, q, q, q, G, tau_f_hat, 0.001), tau_f_hat)
    with pytest.raises(ValueError, match='friction_ff_speed_rad_s'):
        PDParams(friction_ff_speed_rad_s=-0.01)


def test_output_saturates_at_the_torque_limit():
    c = PDController(PDParams(torque_limit_nm=20.0))
    tau = c.step(np.zeros(4), np.zeros(4), np.array([1.0, -1.0, 0.1, 0.0]), np.zeros(4),
                 np.zeros(4), np.zeros(4), 0.001)
    np.testing.assert_allclose(tau, [20.0, -20.0, 5.0, 0.0])


def test_zero_mode_is_zero():
    tau = make_controller('zero').step(np.zeros(4), np.ones(4), np.ones(4), np.ones(4), G,
                                       np.ones(4), 0.001)
    np.testing.assert_array_equal(tau, 0.0)


def test_rbf_basis_and_update_law_hand_computed(rng):
    """phi_j = exp(-|x - m_j|^2 / 2b^2); dW = beta dt s phi^T, s = e' + lambda e."""
    c = RBFController(PDParams(), RBFParams(n_centres=7, seed=3))
    q, qd = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4)
    q_ref, qd_ref = q + rng.normal(0, 0.1, 4), qd + rng.normal(0, 0.1, 4)
    W0 = c.W.copy()
    x = np.concatenate([q, qd])
    phi = np.exp(-np.sum((x - c.centres) ** 2, axis=1) / (2 * 1.2 ** 2))
    s = (qd_ref - qd) + 20.0 * (q_ref - q)
    tau = c.step(q, qd, q_ref, qd_ref, G, np.zeros(4), 0.001)
    np.testing.assert_allclose(c.phi, phi, rtol=1e-10)
    np.testing.assert_allclose(c.tau_rbf, W0 @ phi, rtol=1e-10)
    np.testing.assert_allclose(c.W - W0, 20.0 * 0.001 * np.outer(s, phi), rtol=1e-9)
    pd = 50 * (q_ref - q) + 20 * (qd_ref - qd) + G
    np.testing.assert_allclose(tau, np.clip(pd + W0 @ phi, -20, 20), rtol=1e-10)


def test_rbf_centres_are_seeded_and_inside_the_state_domain():
    a, b = RBFController(rbf=RBFParams(seed=5)), RBFController(rbf=RBFParams(seed=5))
    np.testing.assert_array_equal(a.centres, b.centres)
    assert a.centres.shape == (100, 8)
    lim = RBFParams().limits
    assert np.all(a.centres[:, :4] >= lim.q_min_rad) and np.all(a.centres[:, :4] <= lim.q_max_rad)
    assert np.all(np.abs(a.centres[:, 4:]) <= lim.velocity_limit_rad_s)


def test_rbf_weights_stay_bounded_over_a_120_s_run():
    """A persistent error that the torque cannot remove (target unreachable) for 120 s."""
    c = RBFController(PDParams(), RBFParams(weight_norm_max_nm=30.0))
    q = np.array([0.0, 0.3, 0.0, 0.6])
    for _ in range(12000):  # 120 s at dt = 10 ms
        c.step(q, np.zeros(4), q + 0.5, np.zeros(4), G, np.zeros(4), 0.01)
    assert np.linalg.norm(c.W) <= 30.0 + 1e-9
    assert np.all(np.isfinite(c.W))


@pytest.mark.parametrize('kwargs,name', [
    ({'kp_nm_rad': (50.0, -1.0, 50.0, 50.0)}, 'kp_nm_rad'),
    ({'kd_nm_s_rad': (20.0, 20.0, float('nan'), 20.0)}, 'kd_nm_s_rad'),
    ({'kp_nm_rad': (50.0, 50.0)}, 'kp_nm_rad'),
    ({'torque_limit_nm': 0.0}, 'torque_limit_nm'),
])
def test_bad_pd_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        PDParams(**kwargs)


@pytest.mark.parametrize('kwargs,name', [
    ({'width': -1.0}, 'width'), ({'n_centres': 0}, 'n_centres'),
    ({'learning_rate': float('nan')}, 'learning_rate'), ({'lam_per_s': -2.0}, 'lam_per_s'),
])
def test_bad_rbf_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        RBFParams(**kwargs)


def test_unknown_mode():
    with pytest.raises(ValueError, match='mode'):
        make_controller('pid')
