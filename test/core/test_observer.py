"""Momentum observer: first-order response to a known disturbance, friction estimate."""

import math

import numpy as np
import pytest

from exo_teleop.core.friction import FrictionParams
from exo_teleop.core.observer import MomentumObserver, ObserverParams
from exo_teleop.core.plant import Plant, PlantParams

DT = 0.001
NO_FRICTION = FrictionParams(coulomb_nm=(0.0,) * 4, static_nm=(0.0,) * 4,
                             viscous_nm_s_rad=(0.0,) * 4)


def run_with_hidden_disturbance(disturbance, steps):
    """Plant gets tau + d; the observer only knows tau. Returns the residual history."""
    plant = Plant(PlantParams(friction=NO_FRICTION))
    obs = MomentumObserver()
    q_goal = plant.q.copy()
    tau = np.zeros(4)
    history = []
    for k in range(steps):
        plant.sense()
        st = plant.state
        obs.step(plant.qd, tau, st.M, st.CTqd, st.g, np.zeros(4), DT)
        history.append(obs.r.copy())
        tau = 50.0 * (q_goal - plant.q) - 20.0 * plant.qd + st.g
        # sinusoidal posture change so C^T q' and M(q) matter
        tau += 2.0 * math.sin(2 * math.pi * k * DT)
        plant.step(tau + disturbance, DT)
    return np.array(history)


def test_residual_is_first_order_lowpass_of_the_disturbance():
    """r(t) = (1 - exp(-K_I t)) d: 63.2 % at t = 1/K_I, > 99 % at 5/K_I (K_I = 15)."""
    d = np.array([1.0, -0.5, 0.8, 0.3])
    r = run_with_hidden_disturbance(d, 1000)
    k_tau = int(round(1.0 / 15.0 / DT))
    np.testing.assert_allclose(r[k_tau] / d, 1 - math.exp(-1), atol=0.02)
    np.testing.assert_allclose(r[int(5 / 15 / DT):], np.tile(d, (1000 - 333, 1)), atol=0.01)


def test_no_disturbance_gives_zero_residual():
    r = run_with_hidden_disturbance(np.zeros(4), 500)
    assert np.abs(r).max() < 1e-3


def test_friction_estimate_follows_true_friction_with_correct_sign():
    """tau_f_hat = tau_ext - r equals the first-order low-pass (K_I = 15) of the true friction."""
    plant = Plant(PlantParams())
    obs = MomentumObserver()
    tau = np.zeros(4)
    err, true = [], []
    lowpass = np.zeros(4)
    for k in range(3000):
        plant.sense()
        st = plant.state
        obs.step(plant.qd, tau, st.M, st.CTqd, st.g, plant.tau_ext, DT)
        t = k * DT
        q_ref = plant.params.q0_rad + 0.3 * np.sin(2 * np.pi * 0.5 * t)
        qd_ref = 0.3 * np.pi * np.cos(2 * np.pi * 0.5 * t) * np.ones(4)
        tau = 50.0 * (q_ref - plant.q) + 20.0 * (qd_ref - plant.qd) + st.g
        if k > 500:
            err.append(obs.tau_f_hat - lowpass)
            true.append(plant.tau_f.copy())
        plant.step(tau, DT)
        lowpass += 15.0 * DT * (plant.tau_f - lowpass)
    err, true = np.array(err), np.array(true)
    assert np.sqrt(np.mean(err ** 2)) < 0.05 * np.sqrt(np.mean(true ** 2))
    assert np.mean(np.sign(true) == np.sign(true + err)) > 0.95


@pytest.mark.parametrize('gain', [(15.0, 15.0, 15.0), (15.0, -1.0, 15.0, 15.0),
                                  (15.0, float('nan'), 15.0, 15.0)])
def test_bad_gain_raises_naming_it(gain):
    with pytest.raises(ValueError, match='gain_per_s'):
        ObserverParams(gain_per_s=gain)
