"""The paper's simulation study (section III): one closed loop, four scenarios, metrics.

Loop per 1 ms step k (explicit Euler, as Simulink ode1 in the paper):
  plant.sense(arm cuff points at t_k)   -> F/T forces, model terms at (q_k, q'_k)
  observer.step(...)                    -> r_k, tau_f_hat_k
  reference: admittance.step(tau_ext_k) or the circle's IK table
  controller.step(...)                  -> tau_k (saturated)
  plant.step(tau_k)                     -> (q_{k+1}, q'_{k+1})
The controller and observer use the plant's model terms at the measured state (a perfect
model, as in the paper's simulation); sensors are exact. Metrics are computed after the run.
"""

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .admittance import Admittance, AdmittanceParams
from .controllers import MODES, PDParams, RBFController, RBFParams, make_controller
from .human import HumanArm, HumanArmParams
from .kinematics import point_positions
from .observer import MomentumObserver, ObserverParams
from .plant import Plant, PlantParams
from .tables import N_JOINTS, check_positive
from .trajectory import CircleParams, CirclePath, JointReference
from .wire import Wire, WireParams

SCENARIOS = ('tracking', 'transparency', 'estimation', 'transparency-compare')
PROGRESS_EVERY = 1000  # steps between progress callbacks


@dataclass(frozen=True)
class SimConfig:
    """Everything a scenario needs; every field can be overridden from a YAML file."""

    dt_s: float = 0.001
    duration_s: float = 20.0
    seed: int = 0
    switch_off_s: float = 10.0  # transparency: controller on before, zero torque after
    plant: PlantParams = field(default_factory=PlantParams)
    arm: HumanArmParams = field(default_factory=HumanArmParams)
    circle: CircleParams = field(default_factory=CircleParams)
    pd: PDParams = field(default_factory=PDParams)
    rbf: RBFParams = field(default_factory=RBFParams)
    observer: ObserverParams = field(default_factory=ObserverParams)
    admittance: AdmittanceParams = field(default_factory=AdmittanceParams)
    wire: WireParams = field(default_factory=WireParams)  # off: the paper's ideal loop

    def __post_init__(self):
        check_positive('dt_s', self.dt_s)
        check_positive('duration_s', self.duration_s)
        check_positive('switch_off_s', self.switch_off_s, allow_zero=True)


def override(obj, changes: dict, prefix: str = ''):
    """dataclasses.replace, recursively, from a nested dict; unknown keys raise ValueError."""
    names = {f.name: f for f in dataclasses.fields(obj)}
    kwargs = {}
    for key, value in changes.items():
        if key not in names:
            raise ValueError(f'unknown config key {prefix + key!r}; expected one of '
                             f'{sorted(names)}')
        current = getattr(obj, key)
        if dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise ValueError(f'config key {prefix + key!r} must be a mapping')
            kwargs[key] = override(current, value, f'{prefix}{key}.')
        elif isinstance(current, tuple):
            kwargs[key] = tuple(value) if isinstance(value, list | tuple) else (value,) * len(
                current)
        else:
            kwargs[key] = type(current)(value)
    return dataclasses.replace(obj, **kwargs)


def as_dict(obj) -> dict:
    """Config as plain JSON-able data."""
    return dataclasses.asdict(obj, dict_factory=lambda items: {
        k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in items})


@dataclass
class Run:
    """Time series of one simulated run (rows = steps)."""

    t_s: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    tau_motor: np.ndarray
    tau_ext: np.ndarray  # true interaction torque [N m]
    f_cuff: np.ndarray  # (N, 6) elbow and hand cuff forces [N]
    tau_f: np.ndarray  # true friction
    tau_f_mo: np.ndarray  # momentum-observer friction estimate
    tau_rbf: np.ndarray  # RBF term (zeros without the RBF controller)


class ClosedLoop:
    """Plant + observer + reference + controller for one scenario run."""

    def __init__(self, cfg: SimConfig, mode: str, attach_arm: bool, use_admittance: bool):
        if mode not in MODES:
            raise ValueError(f'controller: must be one of {MODES}, got {mode!r}')
        self.cfg = cfg
        self.plant = Plant(cfg.plant)
        self.exo = self.plant.exo
        self.observer = MomentumObserver(cfg.observer)
        rbf = dataclasses.replace(cfg.rbf, seed=cfg.seed)
        self.controller = make_controller(mode, cfg.pd, rbf)
        self.admittance = Admittance(cfg.admittance) if use_admittance else None
        self.arm = HumanArm(self.exo, cfg.arm) if attach_arm else None
        self.reference = None if use_admittance else JointReference.circle(
            self.exo, cfg.circle, cfg.dt_s)
        self.wire = Wire(cfg.wire, N_JOINTS) if cfg.wire.enabled else None

    def run(self, duration_s: float, off_after_s: float | None = None,
            on_progress: Callable[[int, int], None] | None = None) -> Run:
        """Simulate `duration_s`; after `off_after_s` the motors get zero torque."""
        dt = self.cfg.dt_s
        n = int(round(duration_s / dt))
        t = np.arange(n) * dt
        rec = Run(t, *(np.zeros((n, N_JOINTS)) for _ in range(5)), np.zeros((n, 6)),
                  *(np.zeros((n, N_JOINTS)) for _ in range(3)))
        arm_pos, arm_vel = self.arm.cuff_points(t) if self.arm else (None, None)
        plant, observer, controller = self.plant, self.observer, self.controller
        plant.reset()
        observer.reset()
        controller.reset()
        wire = self.wire
        if wire is not None:
            wire.reset()
        if self.admittance:
            self.admittance.reset(plant.q)
        tau = np.zeros(N_JOINTS)
        zero = np.zeros(N_JOINTS)
        k_off = n if off_after_s is None else int(round(off_after_s / dt))
        rbf = controller if isinstance(controller, RBFController) else None
        admittance, reference, arm = self.admittance, self.reference, self.arm is not None
        rec_q, rec_qd, rec_q_ref, rec_tau = rec.q, rec.qd, rec.q_ref, rec.tau_motor
        rec_ext, rec_f, rec_mo, rec_rbf, rec_fric = (rec.tau_ext, rec.f_cuff, rec.tau_f_mo,
                                                     rec.tau_rbf, rec.tau_f)
        q, qd, st = plant.q, plant.qd, plant.state  # buffers updated in place
        for k in range(n):
            if arm:
                plant.sense(arm_pos[k], arm_vel[k])
            else:
                plant.sense()
            q_m, qd_m = (q, qd) if wire is None else wire.measure(q, qd)
            observer.step(qd_m, tau, st.M, st.CTqd, st.g, plant.tau_ext, dt)
            if admittance is not None:
                q_ref, qd_ref = admittance.step(plant.tau_ext, dt)
            else:
                row = reference.index(k)
                q_ref, qd_ref = reference.q_ref[row], reference.qd_ref[row]
            if k < k_off:
                tau = controller.step(q_m, qd_m, q_ref, qd_ref, st.g, observer.tau_f_hat, dt)
            else:
                tau = zero
            if wire is not None:  # the joint gets the torque of an earlier state
                tau = wire.send(tau)
            rec_q[k] = q
            rec_qd[k] = qd
            rec_q_ref[k] = q_ref
            rec_tau[k] = tau
            rec_ext[k] = plant.tau_ext
            rec_f[k] = plant.f_cuffs.reshape(6)
            rec_mo[k] = observer.tau_f_hat
            if rbf is not None:
                rec_rbf[k] = rbf.tau_rbf
            plant.step(tau, dt)
            rec_fric[k] = plant.tau_f
            if on_progress is not None and k % PROGRESS_EVERY == 0:
                on_progress(k, n)
        return rec


def _rms(x: np.ndarray, axis=0) -> np.ndarray:
    return np.sqrt(np.mean(np.square(x), axis=axis))


def tracking_metrics(loop: ClosedLoop, run: Run) -> dict:
    """Task-space (hand point) and joint-space tracking errors."""
    desired = CirclePath(loop.exo, loop.cfg.circle).position(run.t_s)
    actual = point_positions(loop.exo, run.q, ('hand',))['hand']
    err = np.linalg.norm(actual - desired, axis=1)
    last5 = run.t_s >= run.t_s[-1] - 5.0
    return {
        'task_rms_m': float(_rms(err)),
        'task_rms_last5_m': float(_rms(err[last5])),
        'task_max_m': float(err.max()),
        'joint_rms_rad': _rms(run.q_ref - run.q).tolist(),
    }


def interaction_force_rms(run: Run, mask: np.ndarray) -> float | None:
    """RMS over time of the norm of both cuff forces stacked (6-vector) [N]; None if empty."""
    if not mask.any():
        return None
    return float(np.sqrt(np.mean(np.sum(np.square(run.f_cuff[mask]), axis=1))))


def transparency_metrics(run: Run, switch_s: float) -> dict:
    """Interaction torque per joint and cuff force RMS, admittance on (t < switch) vs off."""
    on = run.t_s < switch_s
    off = ~on
    return {
        'interaction_force_rms_N': {'on': interaction_force_rms(run, on),
                                    'off': interaction_force_rms(run, off)},
        'interaction_torque_rms_Nm': {'on': _rms(run.tau_ext[on]).tolist() if on.any() else None,
                                      'off': _rms(run.tau_ext[off]).tolist() if off.any()
                                      else None},
    }


def convergence_time(t_s: np.ndarray, error: np.ndarray, band: float, window_s: float,
                     onset_s: float) -> float | None:
    """Start (after onset) of the first `window_s` window whose RMS `error` is within `band`."""
    dt = t_s[1] - t_s[0]
    w = max(1, int(round(window_s / dt)))
    sq = np.concatenate([[0.0], np.cumsum(np.square(error))])
    trailing = np.sqrt((sq[w:] - sq[:-w]) / w)  # trailing[i] covers samples i .. i+w-1
    t_start = t_s[:len(trailing)]
    ok = (trailing <= band) & (t_start >= onset_s)
    return float(t_start[np.argmax(ok)] - onset_s) if ok.any() else None


def estimation_metrics(run: Run, window_s: float = 0.5) -> dict:
    """MO vs RBF friction estimates against the true friction torque.

    t10_s: time from motion onset to the start of the first `window_s` window in which the
    RMS of the error norm is within 10 % of the RMS true-friction norm; null if never.
    rms_error_Nm: RMS of the error norm over the run after onset.
    """
    speed = np.linalg.norm(run.qd, axis=1)
    onset_idx = int(np.argmax(speed > 1e-3)) if np.any(speed > 1e-3) else 0
    onset_s = float(run.t_s[onset_idx])
    after = run.t_s >= onset_s
    true_norm_rms = float(_rms(np.linalg.norm(run.tau_f[after], axis=1)))
    out = {'t10_s': {}, 'rms_error_Nm': {}, 'onset_s': onset_s,
           'friction_rms_Nm': true_norm_rms}
    for name, estimate in (('mo', run.tau_f_mo), ('rbf', run.tau_rbf)):
        err = np.linalg.norm(estimate - run.tau_f, axis=1)
        out['t10_s'][name] = convergence_time(run.t_s, err, 0.1 * true_norm_rms, window_s,
                                              onset_s)
        out['rms_error_Nm'][name] = float(_rms(err[after]))
    return out


def run_scenario(scenario: str, cfg: SimConfig, controller: str | None = None,
                 on_progress: Callable[[int, int], None] | None = None) -> tuple[dict, dict]:
    """Run one scenario; returns (result JSON object, {label: Run} time series)."""
    if scenario == 'tracking':
        mode = controller or 'pd_mo'
        loop = ClosedLoop(cfg, mode, attach_arm=False, use_admittance=False)
        run = loop.run(cfg.duration_s, on_progress=on_progress)
        metrics, runs = tracking_metrics(loop, run), {mode: run}
    elif scenario == 'transparency':
        mode = controller or 'rbf'
        loop = ClosedLoop(cfg, mode, attach_arm=True, use_admittance=True)
        run = loop.run(cfg.duration_s, off_after_s=cfg.switch_off_s, on_progress=on_progress)
        metrics, runs = transparency_metrics(run, cfg.switch_off_s), {mode: run}
    elif scenario == 'estimation':
        mode = 'rbf'
        if controller not in (None, 'rbf'):
            raise ValueError('controller: the estimation scenario runs the rbf controller '
                             '(the observer runs alongside)')
        loop = ClosedLoop(cfg, mode, attach_arm=False, use_admittance=False)
        run = loop.run(cfg.duration_s, on_progress=on_progress)
        metrics, runs = estimation_metrics(run), {mode: run}
    elif scenario == 'transparency-compare':
        mode = 'all'
        if controller is not None:
            raise ValueError('controller: transparency-compare runs zero, pd, pd_mo and rbf')
        runs, forces = {}, {}
        for m in MODES:
            loop = ClosedLoop(cfg, m, attach_arm=True, use_admittance=(m != 'zero'))
            runs[m] = loop.run(cfg.duration_s, on_progress=on_progress)
            forces[m] = interaction_force_rms(runs[m], np.ones(len(runs[m].t_s), dtype=bool))
        metrics = {'interaction_force_rms_N': forces}
    else:
        raise ValueError(f'scenario: must be one of {SCENARIOS}, got {scenario!r}')
    result = {'scenario': scenario, 'controller': mode, 'config': as_dict(cfg),
              'metrics': metrics}
    return result, runs
