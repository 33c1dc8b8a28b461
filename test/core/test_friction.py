"""Karnopp stick-slip friction: hand-computed torques, sticking, dissipation."""

import math

import numpy as np
import pytest

from exo_teleop.core.friction import FrictionParams, KarnoppFriction

DT = 0.001
MINV = np.full(4, 1.0 / 0.05)  # 1 / (armature 0.05 kg m^2)


def test_sticks_below_break_away_torque():
    """From rest with 1.5 N m applied (< Fs = 2), friction cancels it: v_next = 0."""
    fr = KarnoppFriction()
    v = np.zeros(4)
    applied = np.array([1.5, -1.9, 0.0, 1.99])
    v_free = v + MINV * applied * DT
    tau_f = fr.torque(v, v_free, MINV, DT)
    np.testing.assert_allclose(tau_f, applied)
    np.testing.assert_allclose(v_free - MINV * tau_f * DT, 0.0, atol=1e-15)
    assert fr.stuck.all()


def test_breaks_away_above_static_torque_and_opposes_motion():
    fr = KarnoppFriction()
    v = np.zeros(4)
    applied = np.array([2.5, -2.5, 3.0, -10.0])
    v_free = v + MINV * applied * DT
    tau_f = fr.torque(v, v_free, MINV, DT)
    np.testing.assert_allclose(tau_f, np.sign(applied) * 2.0)  # Fs at v = 0
    assert not fr.stuck.any()


def test_kinetic_curve_hand_computed():
    """v = 1 rad/s: Fc + (Fs - Fc) exp(-(1/0.05)^2) + Fv = 1.5 + 0 + 0.8; v = 0.05: Stribeck."""
    fr = KarnoppFriction()
    v = np.array([1.0, -1.0, 0.05, -0.05])
    expected = [2.3, -2.3, 1.5 + 0.5 * math.exp(-1) + 0.04, -(1.5 + 0.5 * math.exp(-1) + 0.04)]
    np.testing.assert_allclose(fr.kinetic(v), expected, rtol=1e-12)
    np.testing.assert_allclose(fr.torque(v, v, MINV, DT), expected, rtol=1e-12)


def test_friction_never_does_positive_work(rng):
    fr = KarnoppFriction()
    for _ in range(200):
        v = rng.normal(0, 0.5, 4)
        v_free = v + MINV * rng.normal(0, 5, 4) * DT
        tau_f = fr.torque(v, v_free, MINV, DT)
        v_next = v_free - MINV * tau_f * DT
        assert np.all(tau_f * v_next >= -1e-12)


@pytest.mark.parametrize('kwargs,name', [
    ({'coulomb_nm': (1.0, 1.0, 1.0)}, 'coulomb_nm'),
    ({'viscous_nm_s_rad': (-1.0,) * 4}, 'viscous_nm_s_rad'),
    ({'stribeck_velocity_rad_s': (0.0,) * 4}, 'stribeck_velocity_rad_s'),
    ({'static_nm': (1.0,) * 4}, 'static_nm'),
])
def test_bad_parameters_name_the_field(kwargs, name):
    with pytest.raises(ValueError, match=name):
        FrictionParams(**kwargs)


def test_scaled_friction_is_the_curve_times_the_factor_and_a_negative_one_is_refused():
    """Scaling Fc, Fs and Fv by k (the same Stribeck velocity) scales the kinetic curve by k
    at every speed: the hand-computed curve at 0.7 times the default's."""
    easier = KarnoppFriction(FrictionParams().scaled(0.7))
    v = np.array([-0.3, 0.01, 0.05, 1.0])
    fc, fs, vs, fv = 1.5, 2.0, 0.05, 0.8
    expected = 0.7 * (np.sign(v) * (fc + (fs - fc) * np.exp(-(v / vs) ** 2)) + fv * v)
    np.testing.assert_allclose(easier.kinetic(v), expected, rtol=1e-12)
    with pytest.raises(ValueError, match='friction scale'):
        FrictionParams().scaled(-0.1)
