"""The paper's claims, with the default configuration and a fixed seed (docs/simulation.md).

Each claim compares runs of the same model against each other; none compares a run with a
number the code produced earlier.
"""

import numpy as np
import pytest

from exo_teleop.core.sim import SimConfig, convergence_time, override, run_scenario

CFG = SimConfig(seed=0)


@pytest.fixture(scope='module')
def tracking():
    return {mode: run_scenario('tracking', CFG, mode)[0]['metrics']
            for mode in ('pd', 'pd_mo', 'rbf')}


def test_pd_alone_tracks_at_least_3x_worse_than_pd_mo_and_adapted_rbf(tracking):
    """Paper Figs. 4, 8: low-gain PD cannot follow the circle; PD+MO and RBF can."""
    pd = tracking['pd']['task_rms_m']
    assert pd > 3.0 * tracking['pd_mo']['task_rms_m']
    assert tracking['pd']['task_rms_last5_m'] > 3.0 * tracking['rbf']['task_rms_last5_m']
    assert pd > 0.005  # friction / Kp ~ 2 N m / 50 = 0.04 rad: millimetres to centimetres


def test_mo_friction_estimate_converges_faster_than_rbf():
    """Paper Fig. 7."""
    metrics = run_scenario('estimation', CFG)[0]['metrics']
    assert metrics['t10_s']['mo'] is not None and metrics['t10_s']['rbf'] is not None
    assert metrics['t10_s']['mo'] < metrics['t10_s']['rbf']


def test_admittance_lowers_interaction_force_against_zero_torque():
    """Paper Fig. 9: about 50 % lower with any of the three controllers (one test: the
    comparison is one run of all four)."""
    force = run_scenario('transparency-compare', CFG)[0]['metrics']['interaction_force_rms_N']
    for mode in ('pd', 'pd_mo', 'rbf'):
        assert force[mode] < 0.7 * force['zero'], (mode, force)


def test_switching_admittance_off_raises_interaction_torque():
    """Paper Fig. 5: actuators inactive after t = 10 s -> larger interaction on every joint."""
    metrics = run_scenario('transparency', CFG)[0]['metrics']
    on = np.array(metrics['interaction_torque_rms_Nm']['on'])
    off = np.array(metrics['interaction_torque_rms_Nm']['off'])
    assert np.all(off > 1.5 * on)
    force = metrics['interaction_force_rms_N']
    assert force['off'] > 1.5 * force['on']


def test_convergence_time_on_a_known_signal():
    """An error decaying as exp(-t/0.1) from 1 enters a 0.1 band at t = 0.1 ln 10 = 0.23 s."""
    t = np.arange(0, 3, 0.001)
    err = np.exp(-t / 0.1)
    got = convergence_time(t, err, 0.1, window_s=0.001, onset_s=0.0)
    assert got == pytest.approx(0.1 * np.log(10), abs=2e-3)
    assert convergence_time(t, np.ones_like(t), 0.1, 0.5, 0.0) is None


def test_config_override_validates_keys_and_values():
    cfg = override(CFG, {'rbf': {'n_centres': 50}, 'pd': {'kp_nm_rad': 40.0}})
    assert cfg.rbf.n_centres == 50 and cfg.pd.kp_nm_rad == (40.0,) * 4
    with pytest.raises(ValueError, match='rbf.centers'):
        override(CFG, {'rbf': {'centers': 50}})
    with pytest.raises(ValueError, match='damping_nm_s_rad'):
        override(CFG, {'admittance': {'damping_nm_s_rad': 0.0}})
