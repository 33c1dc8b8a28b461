"""The paper's metrics from recorded sessions (bags), with the simulation's definitions.

Every function takes the `series` of report_cmd.load_series (stamps [s] and arrays in chain
order) and a window [start_s, end_s) on the stamps' clock; nothing here knows ROS.
- tracking: hand-point error |p(q) - p(q_ref)| (q_ref is the IK of the circle), RMS over the
  circle part and over the last 5 s, max; joint RMS of q_ref - q.
- estimation: friction estimates (momentum observer /exo/observer/friction, RBF term
  /exo/controller/rbf) against the mock's true friction: t10 (start of the first 0.5 s window
  whose RMS error norm is within 10 % of the RMS true-friction norm, from motion onset) and
  the RMS error norm after onset (core/sim.py's estimation_metrics).
- transparency: RMS over time of the norm of the 4-vector J_e^T f_e + J_h^T f_h (the F/T
  sensors' joint torque, /exo/external_torque; and the plant's own, /mock/truth/
  external_torque) and of the 6-vector of both cuff forces (/exo/ft/*, /mock/truth/wrench/*).
"""

import math

import numpy as np

from ..core.kinematics import point_positions
from ..core.model import ExoModel
from ..core.sim import convergence_time

WINDOW_S = 0.5  # t10 window (core/sim.py estimation_metrics)
COMMANDED_NM = 0.05  # a /exo/command with any |effort| above this commands torque


def _mask(entry: dict, start_s: float, end_s: float) -> np.ndarray:
    return (entry['stamp'] >= start_s) & (entry['stamp'] < end_s)


def _rms_norm(rows: np.ndarray) -> float | None:
    if not len(rows):
        return None
    return float(math.sqrt(np.mean(np.sum(np.square(rows), axis=1))))


def tracking(series: dict, start_s: float, end_s: float, exo: ExoModel) -> dict:
    """Hand-point and joint tracking errors in [start, end) and over its last 5 s."""
    js, ref = series['/exo/joint_states'], series['/exo/reference']
    mask = _mask(js, start_s, end_s)
    t = js['stamp'][mask]
    q = js['values']['position'][mask]
    q_ref = np.column_stack([np.interp(t, ref['stamp'], ref['values']['position'][:, j])
                             for j in range(q.shape[1])])
    hand = point_positions(exo, q, ('hand',))['hand']
    hand_ref = point_positions(exo, q_ref, ('hand',))['hand']
    err = np.linalg.norm(hand - hand_ref, axis=1)
    last5 = t >= t[-1] - 5.0
    return {'task_rms_m': float(np.sqrt(np.mean(err ** 2))),
            'task_rms_last5_m': float(np.sqrt(np.mean(err[last5] ** 2))),
            'task_max_m': float(err.max()),
            'joint_rms_rad': np.sqrt(np.mean((q_ref - q) ** 2, axis=0)).tolist(),
            'path_m': hand[last5][:, 1:].tolist()[::10],  # y-z for the figure
            'path_ref_m': hand_ref[last5][:, 1:].tolist()[::10]}


def estimation(series: dict, start_s: float, end_s: float) -> dict:
    """t10 and RMS error of the MO and RBF friction estimates against the true friction."""
    truth = series.get('/mock/truth/friction')
    js = series['/exo/joint_states']
    mask = _mask(js, start_s, end_s)
    t = js['stamp'][mask]
    speed = np.linalg.norm(js['values']['velocity'][mask], axis=1)
    onset_s = float(t[int(np.argmax(speed > 1e-3))]) if np.any(speed > 1e-3) else float(t[0])
    out = {'t10_s': {}, 'rms_error_Nm': {}, 'onset_s': onset_s - start_s}
    if truth is None:
        out['note'] = 'no true friction (real hardware): t10 needs the mock'
        return out
    tm = _mask(truth, onset_s, end_s)
    t_truth, tau_f = truth['stamp'][tm], truth['values']['effort'][tm]
    friction_rms = float(np.sqrt(np.mean(np.sum(tau_f ** 2, axis=1))))
    out['friction_rms_Nm'] = friction_rms
    for name, topic in (('mo', '/exo/observer/friction'), ('rbf', '/exo/controller/rbf')):
        entry = series.get(topic)
        if entry is None or not len(entry['stamp']):
            out['t10_s'][name] = out['rms_error_Nm'][name] = None
            continue
        estimate = np.column_stack([np.interp(t_truth, entry['stamp'],
                                              entry['values']['effort'][:, j])
                                    for j in range(tau_f.shape[1])])
        err = np.linalg.norm(estimate - tau_f, axis=1)
        out['t10_s'][name] = convergence_time(t_truth, err, 0.1 * friction_rms, WINDOW_S,
                                              onset_s)
        out['rms_error_Nm'][name] = float(np.sqrt(np.mean(err ** 2)))
    return out


def transparency(series: dict, start_s: float, end_s: float) -> dict:
    """Interaction torque and cuff force RMS, from the sensors and (mock) the truth."""
    out = {}
    for key, topic in (('interaction_torque_rms_Nm', '/exo/external_torque'),
                       ('truth_interaction_torque_rms_Nm', '/mock/truth/external_torque')):
        entry = series.get(topic)
        out[key] = None if entry is None else _rms_norm(
            entry['values']['effort'][_mask(entry, start_s, end_s)])
        if entry is not None:
            tau = entry['values']['effort'][_mask(entry, start_s, end_s)]
            out[key.replace('_rms_Nm', '_rms_per_joint_Nm')] = \
                np.sqrt(np.mean(tau ** 2, axis=0)).tolist()
    for key, prefix in (('interaction_force_rms_N', '/exo/ft'),
                        ('truth_interaction_force_rms_N', '/mock/truth/wrench')):
        parts = [series.get(f'{prefix}/{name}') for name in ('elbow', 'hand')]
        if any(p is None for p in parts):
            out[key] = None
            continue
        forces = [p['values']['wrench'][_mask(p, start_s, end_s), :3] for p in parts]
        n = min(len(f) for f in forces)
        out[key] = _rms_norm(np.hstack([forces[0][:n], forces[1][:n]]))
    return out


def commanded_fraction(series: dict, start_s: float, end_s: float) -> float | None:
    """Fraction of the window's /exo/command samples that command torque (any joint above
    COMMANDED_NM): a controller session that ran as asked is near 1 (zero torque: near 0)."""
    entry = series.get('/exo/command')
    if entry is None or 'effort' not in entry['values']:
        return None
    effort = entry['values']['effort'][_mask(entry, start_s, end_s)]
    if not len(effort):
        return None
    return float(np.mean(np.abs(effort).max(axis=1) > COMMANDED_NM))


def loop_stats(diagnostics: list[dict]) -> dict:
    """Median rate and state age of the loop ('rt_loop: loop' key/values, once a second)."""
    if not diagnostics:
        return {'rate_hz': None, 'state_age_ms_p50': None, 'state_age_ms_p99': None}

    def median(key):
        values = [float(d[key]) for d in diagnostics if key in d]
        values = [v for v in values if math.isfinite(v)]
        return float(np.median(values)) if values else None
    return {'rate_hz': median('rate_hz'), 'state_age_ms_p50': median('state_age_p50_ms'),
            'state_age_ms_p99': median('state_age_p99_ms')}
