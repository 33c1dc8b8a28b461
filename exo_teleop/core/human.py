"""The human arm of the simulation: a prescribed motion, not moved by the interaction.

Same kinematic structure as the exoskeleton, its shoulder centre offset from the
exoskeleton's by `shoulder_offset_m` (paper: 5 cm). Its joints move in sinusoids around a
centre posture, scaled by a smooth 0 -> 1 ramp so the motion starts from rest.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from .kinematics import point_positions
from .model import ExoModel
from .tables import N_JOINTS, SENSOR_FRAMES, check_positive, check_vector, home_posture


def smoothstep(x):
    """The quintic 10 x^3 - 15 x^4 + 6 x^5 of x in [0, 1] (a float or an array): 0 -> 1 with
    zero velocity and acceleration at both ends."""
    return x * x * x * (10.0 + x * (-15.0 + 6.0 * x))


def smooth_ramp(t_s: np.ndarray, ramp_s: float) -> np.ndarray:
    """Quintic smoothstep 0 -> 1 over [0, ramp_s] (zero velocity and acceleration at ends)."""
    if ramp_s <= 0.0:
        return np.ones_like(np.asarray(t_s, dtype=float))
    return smoothstep(np.clip(np.asarray(t_s, dtype=float) / ramp_s, 0.0, 1.0))


@dataclass(frozen=True)
class HumanArmParams:
    """Prescribed arm motion: q(t) = centre + ramp(t) amplitude sin(2 pi t / period + phase)."""

    shoulder_offset_m: tuple = (0.0, 0.0, 0.05)  # arm shoulder centre - exo shoulder, exo_base
    centre_rad: tuple = field(default_factory=home_posture)
    amplitude_rad: tuple = (0.3, 0.25, 0.3, 0.4)
    phase_rad: tuple = (0.0, 0.0, 0.0, 0.0)
    period_s: float = 4.0
    ramp_s: float = 1.0

    def __post_init__(self):
        check_vector('shoulder_offset_m', self.shoulder_offset_m, 3)
        for name in ('centre_rad', 'amplitude_rad', 'phase_rad'):
            check_vector(name, getattr(self, name), N_JOINTS)
        check_positive('period_s', self.period_s)
        check_positive('ramp_s', self.ramp_s, allow_zero=True)

    @property
    def free_length_m(self) -> float:
        """Cuff spring free length [m] = the shoulder offset distance (paper section III-A)."""
        return float(np.linalg.norm(self.shoulder_offset_m))


class HumanArm:
    """Joint motion and cuff-point positions/velocities of the prescribed arm."""

    def __init__(self, exo: ExoModel, params: HumanArmParams = HumanArmParams(),
                 joint_motion=None):
        """joint_motion: optional callable t (N,) -> q (N, 4) replacing the sinusoids."""
        self.exo = exo
        self.params = params
        self.joint_motion = joint_motion
        self._centre = np.asarray(params.centre_rad, dtype=float)
        self._amplitude = np.asarray(params.amplitude_rad, dtype=float)
        self._phase = np.asarray(params.phase_rad, dtype=float)
        self._offset = np.asarray(params.shoulder_offset_m, dtype=float)
        self._state = None  # pinocchio state for cuff_points_at, made on first use
        # the sinusoids' constants as floats, for the scalar path of cuff_points_at
        self._sines = list(zip(params.centre_rad, params.amplitude_rad, params.phase_rad,
                               strict=True))

    def joint_positions(self, t_s: np.ndarray) -> np.ndarray:
        """Arm joint angles [rad] at times t_s (N,) -> (N, 4)."""
        if self.joint_motion is not None:
            return self.joint_motion(np.asarray(t_s, dtype=float))
        t = np.asarray(t_s, dtype=float)[:, None]
        omega = 2.0 * np.pi / self.params.period_s
        ramp = smooth_ramp(t, self.params.ramp_s)
        return self._centre + ramp * self._amplitude * np.sin(omega * t + self._phase)

    def _joint_positions_scalar(self, times_s) -> np.ndarray:
        """joint_positions of a few times with math instead of numpy broadcasting (a third of
        the cost for the three samples of cuff_points_at; the same numbers to rounding);
        sinusoids only."""
        omega = 2.0 * math.pi / self.params.period_s
        ramp_s = self.params.ramp_s
        rows = []
        for t in times_s:
            ramp = smoothstep(min(max(t / ramp_s, 0.0), 1.0)) if ramp_s > 0.0 else 1.0
            rows.append([c + ramp * a * math.sin(omega * t + ph) for c, a, ph in self._sines])
        return np.array(rows)

    def cuff_points(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cuff points (elbow_ft, hand_ft of the arm) at times t_s: positions and velocities.

        Returns (N, 2, 3) arrays [m], [m/s]: [elbow cuff, hand cuff] in exo_base.
        Velocities are central differences over a 1e-4 s step (error ~1e-9 m/s here).
        """
        t = np.asarray(t_s, dtype=float)
        h = 1e-4
        positions = []
        for tk in (t - h, t, t + h):
            pts = point_positions(self.exo, self.joint_positions(tk), SENSOR_FRAMES)
            positions.append(np.stack([pts['elbow_ft'], pts['hand_ft']], axis=1)
                             + self._offset)
        return positions[1], (positions[2] - positions[0]) / (2.0 * h)

    def cuff_points_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """One sample of `cuff_points` ((2, 3) position, velocity) with pinocchio: ~10x cheaper
        than the vectorized path for a single time (the mock hardware's real-time loop)."""
        if self._state is None:
            self._state = self.exo.state()
        h = 1e-4
        times = (t_s - h, t_s, t_s + h)
        q_arm = (self.joint_positions(np.array(times)) if self.joint_motion is not None
                 else self._joint_positions_scalar(times))
        qd_arm = (q_arm[2] - q_arm[0]) / (2.0 * h)
        st = self._state.update_kinematics(q_arm[1])
        pos = np.stack([st.p_elbow, st.p_hand]) + self._offset
        vel = (st.J_lin @ qd_arm).reshape(2, 3)
        return pos, vel


def random_smooth_motion(params: HumanArmParams, seed: int, n_sines: int = 3):
    """A seeded sum of `n_sines` sinusoids per joint (0.05-0.3 Hz), |q - centre| <= amplitude."""
    rng = np.random.default_rng(seed)
    freq_hz = rng.uniform(0.05, 0.3, size=(n_sines, N_JOINTS))
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(n_sines, N_JOINTS))
    weight = rng.uniform(0.5, 1.0, size=(n_sines, N_JOINTS))
    weight /= weight.sum(axis=0)
    centre = np.asarray(params.centre_rad, dtype=float)
    amplitude = np.asarray(params.amplitude_rad, dtype=float)

    def motion(t_s: np.ndarray) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)[:, None, None]
        wave = np.sum(weight * (np.sin(2 * np.pi * freq_hz * t + phase) - np.sin(phase)), axis=1)
        return centre + smooth_ramp(t[:, 0], params.ramp_s) * amplitude * 0.5 * wave

    return motion


class CuffTrack:
    """The arm's cuff points at times that only move forward (a plant's steps), from exact
    samples `knot_s` apart (`HumanArm.cuff_points_at`) by cubic Hermite interpolation: the
    positions with their velocities as tangents, the velocities as the cubic's derivative.
    The arm moves below a few hertz, so at 10 ms knots the error is below 1e-8 m and 1e-6
    m/s (test_plant.py), for a tenth of the cost of an exact sample per step.

    `at(t)` returns new (2, 3) arrays [m], [m/s]: [elbow cuff, hand cuff] in exo_base."""

    def __init__(self, arm: HumanArm, knot_s: float = 0.01):
        check_positive('knot_s', knot_s)
        self.arm, self.knot_s = arm, knot_s
        self.exact_samples = 0  # cuff_points_at calls so far
        self._k0 = None  # index of the knot at or before the last t
        self._p1v1 = None  # the exact sample at the knot after it (flat)
        self._coefficients = None  # (4, 6): the cubic in s between the two knots

    def _sample(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        self.exact_samples += 1
        pos, vel = self.arm.cuff_points_at(k * self.knot_s)
        return pos.ravel(), vel.ravel()

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        h = self.knot_s
        k = math.floor(t_s / h)
        if k != self._k0:
            if self._k0 is not None and k == self._k0 + 1:  # the next interval: one sample
                p0, v0 = self._p1v1
            else:
                p0, v0 = self._sample(k)
            p1, v1 = self._p1v1 = self._sample(k + 1)
            m0, m1 = h * v0, h * v1  # the tangents in s = (t - t_k) / h
            # p(s) = sum_i c_i s^i, the cubic through (p0, m0) at s = 0 and (p1, m1) at 1
            self._coefficients = np.array([p0, m0, 3.0 * (p1 - p0) - 2.0 * m0 - m1,
                                           2.0 * (p0 - p1) + m0 + m1])
            self._k0 = k
        s = t_s / h - k
        basis = np.array([[1.0, s, s * s, s * s * s],
                          [0.0, 1.0 / h, 2.0 * s / h, 3.0 * s * s / h]])
        pos_vel = basis @ self._coefficients  # (2, 6): position, velocity
        return pos_vel[0].reshape(2, 3), pos_vel[1].reshape(2, 3)
