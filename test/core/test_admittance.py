"""Admittance reference (eq. 6): mass-damper step response, spring equilibrium, clamps."""

import math

import numpy as np
import pytest

from exo_teleop.core.admittance import Admittance, AdmittanceParams
from exo_teleop.core.tables import default_limits

DT = 0.001
HOME = np.array([0.0, 0.3, 0.0, 0.6])


def run(adm, tau, seconds):
    for _ in range(int(round(seconds / DT))):
        q_ref, qd_ref = adm.step(tau, DT)
    return q_ref.copy(), qd_ref.copy()


def test_constant_torque_gives_mass_damper_response():
    """v(t) = tau/D (1 - exp(-t D/M)); M = 0.2, D = 1 -> time constant 0.2 s."""
    adm = Admittance(AdmittanceParams())
    adm.reset(HOME)
    tau = np.array([0.3, -0.2, 0.1, 0.25])
    _, v = run(adm, tau, 0.2)
    np.testing.assert_allclose(v, tau * (1 - math.exp(-1)), rtol=0.01)
    _, v = run(adm, tau, 1.8)
    np.testing.assert_allclose(v, tau, rtol=0.01)


def test_stiffness_gives_spring_equilibrium_around_the_anchor():
    adm = Admittance(AdmittanceParams(stiffness_nm_rad=(10.0,) * 4, damping_nm_s_rad=(5.0,) * 4))
    adm.reset(HOME)
    tau = np.array([0.5, -0.5, 1.0, 0.2])
    q_ref, _ = run(adm, tau, 10.0)
    np.testing.assert_allclose(q_ref - HOME, tau / 10.0, atol=1e-4)


def test_speed_and_joint_limits_are_enforced():
    adm = Admittance(AdmittanceParams(damping_nm_s_rad=(0.1,) * 4))
    adm.reset(HOME)
    _, v = run(adm, np.array([50.0, -50.0, 50.0, -50.0]), 0.5)
    np.testing.assert_allclose(np.abs(v), 1.0)
    q_ref, v = run(adm, np.array([50.0, -50.0, 50.0, -50.0]), 5.0)
    lim = default_limits()
    np.testing.assert_allclose(q_ref, [lim.q_max_rad[0], lim.q_min_rad[1], lim.q_max_rad[2],
                                       lim.q_min_rad[3]])
    np.testing.assert_array_equal(v, 0.0)


@pytest.mark.parametrize('kwargs,name', [
    ({'inertia_kgm2': (0.2, 0.0, 0.2, 0.2)}, 'inertia_kgm2'),
    ({'damping_nm_s_rad': (-1.0,) * 4}, 'damping_nm_s_rad'),
    ({'stiffness_nm_rad': (float('nan'),) * 4}, 'stiffness_nm_rad'),
    ({'inertia_kgm2': (0.2,) * 3}, 'inertia_kgm2'),
])
def test_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        AdmittanceParams(**kwargs)
