"""The experiment metrics on hand-built series with answers worked out here."""

import math

import numpy as np
import pytest
from reference_model import point

from exo_teleop.core.model import ExoModel
from exo_teleop.tools import experiment_metrics as em


def entry(t, **values):
    return {'stamp': np.asarray(t, dtype=float),
            'values': {k: np.asarray(v, dtype=float) for k, v in values.items()}}


def test_tracking_error_is_the_hand_distance_by_the_tests_own_kinematics():
    t = np.arange(0.0, 10.0, 0.01)
    q_ref = np.tile([0.0, 0.3, 0.0, 0.6], (len(t), 1))
    q = q_ref.copy()
    q[t >= 5.0, 3] += 0.01  # the elbow 10 mrad off in the last 5 s
    series = {'/exo/joint_states': entry(t, position=q),
              '/exo/reference': entry(t, position=q_ref)}
    m = em.tracking(series, 0.0, 10.0, ExoModel())
    expected = np.linalg.norm(point(q[-1], 'hand') - point(q_ref[-1], 'hand'))
    assert m['task_rms_last5_m'] == pytest.approx(expected, rel=2e-3)  # 1 of 500 at 0
    assert m['task_rms_m'] == pytest.approx(expected * math.sqrt(0.5), rel=0.01)
    assert m['joint_rms_rad'][3] == pytest.approx(0.01 * math.sqrt(0.5), rel=0.01)


def test_transparency_rms_of_the_norms():
    t = np.arange(0.0, 4.0, 0.001)
    tau = np.tile([3.0, 0.0, 4.0, 0.0], (len(t), 1))  # norm 5
    f = np.tile([1.0, 2.0, 2.0, 0.0, 0.0, 0.0], (len(t), 1))  # force norm 3 per cuff
    series = {'/exo/external_torque': entry(t, effort=tau),
              '/exo/ft/elbow': entry(t, wrench=f), '/exo/ft/hand': entry(t, wrench=f)}
    m = em.transparency(series, 1.0, 3.0)
    assert m['interaction_torque_rms_Nm'] == pytest.approx(5.0)
    assert m['interaction_force_rms_N'] == pytest.approx(math.sqrt(18.0))
    assert m['interaction_torque_rms_per_joint_Nm'] == pytest.approx([3.0, 0.0, 4.0, 0.0])
    assert m['truth_interaction_torque_rms_Nm'] is None


def test_estimation_t10_of_an_exponential_convergence():
    """Error e^{-t/tau} of a 2 N m friction: within 10 % (0.2 N m) once the 0.5 s window's RMS
    is; an estimate that never converges has no t10."""
    t = np.arange(0.0, 10.0, 0.001)
    friction = np.tile([2.0, 0.0, 0.0, 0.0], (len(t), 1))
    fast = friction.copy()
    fast[:, 0] -= 2.0 * np.exp(-t / 0.5)
    slow = friction * 0.5
    velocity = np.tile([0.1, 0.0, 0.0, 0.0], (len(t), 1))
    series = {'/exo/joint_states': entry(t, velocity=velocity),
              '/mock/truth/friction': entry(t, effort=friction),
              '/exo/observer/friction': entry(t, effort=fast),
              '/exo/controller/rbf': entry(t, effort=slow)}
    m = em.estimation(series, 0.0, 10.0)
    # the window starting at t0 has RMS of 2 e^{-t/0.5} over [t0, t0+0.5] <= 0.2
    window = np.arange(0.0, 0.5, 0.001)
    rms = [math.sqrt(np.mean((2.0 * np.exp(-(t0 + window) / 0.5)) ** 2))
           for t0 in np.arange(0.0, 3.0, 0.001)]
    expected = 0.001 * int(np.argmax(np.array(rms) <= 0.2))
    assert m['t10_s']['mo'] == pytest.approx(expected, abs=0.002)
    assert m['t10_s']['rbf'] is None
    assert m['rms_error_Nm']['rbf'] == pytest.approx(1.0, rel=1e-3)


def test_commanded_fraction_counts_the_window_samples_that_command_torque():
    t = np.arange(0.0, 10.0, 0.01)  # 1000 samples; window [2, 8): 600
    effort = np.zeros((len(t), 4))
    effort[(t >= 3.0) & (t < 6.0), 2] = 0.2  # 300 samples with 0.2 N m on one joint
    effort[(t >= 6.0) & (t < 7.0), 1] = 0.01  # 100 below the 0.05 N m threshold
    series = {'/exo/command': entry(t, effort=effort)}
    assert em.commanded_fraction(series, 2.0, 8.0) == pytest.approx(300 / 600)
    assert em.commanded_fraction({}, 2.0, 8.0) is None


def test_a_check_on_a_session_that_did_not_run_as_asked_is_not_judged():
    from exo_teleop.tools.experiment_cmd import verdicts
    metrics = {'interaction_torque_rms_Nm': {'zero': 3.0, 'pd': 1.2, 'pd_mo': 1.5},
               'interaction_force_rms_N': {'zero': 10.0, 'pd': 5.0, 'pd_mo': 7.0}}
    healthy = {'valid': True}
    checks = verdicts('transparency', metrics, {'zero': healthy, 'pd': healthy,
                                                'pd_mo': {'valid': False}})
    assert checks == [('interaction torque pd / zero', '0.40x', True),
                      ('interaction torque pd_mo / zero',
                       '0.50x (session pd_mo did not run as asked)', None),
                      ('cuff force pd / zero', '0.50x', True),
                      ('cuff force pd_mo / zero', '0.70x (session pd_mo did not run as asked)',
                       None)]
    assert verdicts('transparency', metrics)[3] == ('cuff force pd_mo / zero', '0.70x', False)
