"""The tracking study's task-space circle and its joint-space reference (IK).

The `hand` point traces a circle of radius r around its position at q_home, in the base
y-z plane, period T, the radius ramped in by a quintic smoothstep over `ramp_s` so the motion
starts from rest. Inverse kinematics: damped least squares on the 3-D hand position with a
posture task (towards q_home) in the null space, warm-started along the path.
"""

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .human import smooth_ramp
from .model import ExoModel
from .tables import N_JOINTS, check_positive, check_vector, home_posture


@dataclass(frozen=True)
class CircleParams:
    """Circle of the hand point (the simulation study's defaults, docs/simulation.md)."""

    radius_m: float = 0.05
    period_s: float = 4.0
    ramp_s: float = 1.0
    q_home_rad: tuple = field(default_factory=home_posture)
    ik_damping: float = 1e-3  # DLS damping lambda [m]
    ik_posture_gain: float = 0.2  # null-space pull towards q_home per iteration
    ik_iterations: int = 2  # per sample, warm-started (the first sample gets 20)
    ik_step_s: float = 0.005  # IK sample spacing; positions/velocities interpolated between

    def __post_init__(self):
        check_positive('radius_m', self.radius_m, allow_zero=True)
        check_positive('period_s', self.period_s)
        check_positive('ramp_s', self.ramp_s, allow_zero=True)
        check_vector('q_home_rad', self.q_home_rad, N_JOINTS)
        check_positive('ik_damping', self.ik_damping)
        check_positive('ik_step_s', self.ik_step_s)


class CirclePath:
    """Task-space path p(t) [m] of the hand point in exo_base."""

    def __init__(self, exo: ExoModel, params: CircleParams = CircleParams()):
        self.params = params
        state = exo.state()
        q_home = np.asarray(params.q_home_rad, dtype=float)
        state.update(q_home, np.zeros(N_JOINTS), coriolis=False)
        self.centre_m = state.frame_pose('hand')[:3, 3]

    def position(self, t_s: np.ndarray) -> np.ndarray:
        """Desired hand positions at times t_s (N,) -> (N, 3)."""
        t = np.asarray(t_s, dtype=float)
        phase = 2.0 * np.pi * t / self.params.period_s
        rho = self.params.radius_m * smooth_ramp(t, self.params.ramp_s)
        out = np.tile(self.centre_m, (len(t), 1))
        out[:, 1] = self.centre_m[1] + rho * np.cos(phase)
        out[:, 2] = self.centre_m[2] + rho * np.sin(phase)
        return out


def solve_ik(exo: ExoModel, targets_m: np.ndarray, params: CircleParams) -> np.ndarray:
    """Joint positions (N, 4) that put `hand` on targets (N, 3), warm-started sample to sample."""
    model, data = exo.model, exo.model.createData()
    fid = exo.frame_ids['hand']
    q_home = np.asarray(params.q_home_rad, dtype=float)
    q = q_home.copy()
    lam2 = params.ik_damping ** 2
    out = np.empty((len(targets_m), N_JOINTS))
    eye3, eye4 = np.eye(3), np.eye(N_JOINTS)
    for k, target in enumerate(targets_m):
        for _ in range(params.ik_iterations if k else 20):
            pin.forwardKinematics(model, data, q)
            pin.updateFramePlacement(model, data, fid)
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            err = target - data.oMf[fid].translation
            J_pinv = J.T @ np.linalg.inv(J @ J.T + lam2 * eye3)
            null = eye4 - J_pinv @ J
            q = q + J_pinv @ err + params.ik_posture_gain * null @ (q_home - q)
        out[k] = q
    return out


class JointReference:
    """A sampled joint reference (q_ref, q_ref') on a fixed time grid, read step by step.

    For the circle: IK is solved every `ik_step_s` over the ramp plus one period (positions
    and central-difference velocities linearly interpolated to the loop step; the error of
    that is ~1e-6 rad here) and then repeated with the period (the IK solution is periodic).
    """

    def __init__(self, q_ref: np.ndarray, qd_ref: np.ndarray, dt: float,
                 period_start: int | None = None):
        self.q_ref = np.asarray(q_ref, dtype=float)
        self.qd_ref = np.asarray(qd_ref, dtype=float)
        self.dt = dt
        self._start = period_start

    def index(self, k: int) -> int:
        """Row of step k (wraps into the periodic part when there is one)."""
        n = len(self.q_ref)
        if k < n:
            return k
        if self._start is None:
            return n - 1
        return self._start + (k - self._start) % (n - self._start)

    @classmethod
    def circle(cls, exo: ExoModel, params: CircleParams, dt: float) -> 'JointReference':
        """IK of the hand circle over ramp + one period at step dt."""
        path = CirclePath(exo, params)
        n_ramp = int(round(params.ramp_s / dt))
        n_period = int(round(params.period_s / dt))
        t_end = (n_ramp + n_period) * dt
        t_coarse = np.arange(0.0, t_end + params.ik_step_s, params.ik_step_s)
        q_coarse = solve_ik(exo, path.position(t_coarse), params)
        qd_coarse = np.gradient(q_coarse, t_coarse, axis=0)
        t = np.arange(n_ramp + n_period) * dt  # the end sample equals row n_ramp: dropped
        q = np.column_stack([np.interp(t, t_coarse, q_coarse[:, j]) for j in range(N_JOINTS)])
        qd = np.column_stack([np.interp(t, t_coarse, qd_coarse[:, j])
                              for j in range(N_JOINTS)])
        return cls(q, qd, dt, period_start=n_ramp)


class ApproachThenCircle:
    """The circle reference, entered smoothly from wherever the arm is.

    For t < approach_s the reference moves from q_start to the circle's first sample with a
    quintic smoothstep (zero velocity at both ends); after that it is the circle reference
    (its own radius ramp, then periodic). `sample(t)` returns (q_ref [rad], q_ref' [rad/s]).
    """

    def __init__(self, reference: JointReference, q_start: np.ndarray, approach_s: float):
        check_positive('approach_s', approach_s, allow_zero=True)
        self.reference = reference
        self.q_start = np.array(q_start, dtype=float)
        self.approach_s = float(approach_s)
        self._delta = reference.q_ref[0] - self.q_start

    def sample(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Reference at t_s seconds after the start (new arrays)."""
        if t_s < self.approach_s:
            x = max(t_s, 0.0) / self.approach_s
            s = x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
            ds = 30.0 * x * x * (1.0 - x) ** 2 / self.approach_s
            return self.q_start + s * self._delta, ds * self._delta
        ref = self.reference
        row = ref.index(int(round((t_s - self.approach_s) / ref.dt)))
        return ref.q_ref[row].copy(), ref.qd_ref[row].copy()
