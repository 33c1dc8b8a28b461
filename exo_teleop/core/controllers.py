"""Joint-space controllers of the paper (section II-A), all saturated at the torque limit.

Every controller maps (q, q', q_ref, q_ref', g(q), tau_f_hat) to a motor torque [N m]:
- `zero`:  0 (transparency baseline)
- `pd`:    Kp (q_ref - q) + Kd (q_ref' - q') + g(q)
- `pd_mo`: the above + tau_f_hat (friction feed-forward from the momentum observer), faded
  in with the reference's speed (PDParams.friction_ff_speed_rad_s)
- `rbf`:   the PD + g + W phi(x), x = [q, q'], W' = beta s phi^T, s = e' + lambda e (eq. 5)
"""

from dataclasses import dataclass, field

import numpy as np

from .tables import (
    N_JOINTS,
    JointLimits,
    check_positive,
    check_vector,
    clip_inplace,
    default_limits,
)

MODES = ('zero', 'pd', 'pd_mo', 'rbf')
FRICTION_FF_SPEED_RAD_S = 0.01  # see PDParams.friction_ff_speed_rad_s


def _check_gains(name: str, value) -> np.ndarray:
    arr = check_vector(name, value, N_JOINTS)
    if np.any(arr < 0.0):
        raise ValueError(f'{name}: gains must be >= 0, got {arr.tolist()}')
    return arr


@dataclass(frozen=True)
class PDParams:
    """PD + gravity gains (paper Table IV) and the output torque limit."""

    kp_nm_rad: tuple = (50.0,) * N_JOINTS
    kd_nm_s_rad: tuple = (20.0,) * N_JOINTS
    torque_limit_nm: float = 20.0
    # pd_mo: the friction feed-forward fades in with the reference's speed, full above this
    # (0: always full, as the paper writes it; at rest it hunts, see friction_share)
    friction_ff_speed_rad_s: float = FRICTION_FF_SPEED_RAD_S

    def __post_init__(self):
        _check_gains('kp_nm_rad', self.kp_nm_rad)
        _check_gains('kd_nm_s_rad', self.kd_nm_s_rad)
        check_positive('torque_limit_nm', self.torque_limit_nm)
        check_positive('friction_ff_speed_rad_s', self.friction_ff_speed_rad_s, allow_zero=True)


@dataclass(frozen=True)
class RBFParams:
    """Adaptive RBF term (eq. 5, Table IV). Centres uniform in the state domain, seeded."""

    n_centres: int = 100  # 100 in simulation, 50 on hardware
    width: float = 1.2  # b
    lam_per_s: float = 20.0  # lambda in s = e' + lambda e
    learning_rate: float = 20.0  # beta
    seed: int = 0
    weight_init_std_nm: float = 0.01  # W(0) ~ N(0, std^2) (paper: "a random matrix")
    weight_norm_max_nm: float = 100.0  # projection radius of ||W||_F (keeps W bounded)
    limits: JointLimits = field(default_factory=default_limits)

    def __post_init__(self):
        if int(self.n_centres) != self.n_centres or self.n_centres < 1:
            raise ValueError(f'n_centres: must be an integer >= 1, got {self.n_centres}')
        check_positive('width', self.width)
        check_positive('lam_per_s', self.lam_per_s, allow_zero=True)
        check_positive('learning_rate', self.learning_rate, allow_zero=True)
        check_positive('weight_init_std_nm', self.weight_init_std_nm, allow_zero=True)
        check_positive('weight_norm_max_nm', self.weight_norm_max_nm)


class PDController:
    """`pd` (PD + gravity) or, with `friction_feedforward`, `pd_mo`."""

    def __init__(self, params: PDParams = PDParams(), friction_feedforward: bool = False):
        self.params = params
        self.friction_feedforward = friction_feedforward
        self._kp = np.asarray(params.kp_nm_rad, dtype=float)
        self._kd = np.asarray(params.kd_nm_s_rad, dtype=float)
        self._limit = params.torque_limit_nm
        self.tau = np.zeros(N_JOINTS)
        self._share = np.zeros(N_JOINTS)  # friction_share's buffer
        self._feedforward = np.zeros(N_JOINTS)

    def reset(self) -> None:
        """No internal state beyond the last output."""
        self.tau[:] = 0.0

    def pd_gravity(self, q, qd, q_ref, qd_ref, g) -> np.ndarray:
        """Kp e + Kd e' + g, unsaturated (a new array)."""
        return self._kp * (q_ref - q) + self._kd * (qd_ref - qd) + g

    def friction_share(self, qd_ref) -> np.ndarray | float:
        """How much of the observer's friction estimate is fed forward, per joint: |q_ref'| /
        friction_ff_speed_rad_s, at most 1 (1 when that speed is 0); this object's buffer.

        At rest the friction is static: it balances whatever the motor gives, so the
        observer's residual follows the PD term and, fed forward, integrates it like an
        I-term until the joint breaks away and sticks again (a limit cycle: +-2.2 N m at the
        elbow, idle, in lockstep). A reference at rest asks for no friction to be overcome,
        and the feed-forward is off there."""
        speed = self.params.friction_ff_speed_rad_s
        if speed <= 0.0:
            return 1.0
        share = np.abs(qd_ref, out=self._share)  # in place: no array per cycle
        share /= speed
        return np.minimum(share, 1.0, out=share)

    def step(self, q, qd, q_ref, qd_ref, g, tau_f_hat, dt: float) -> np.ndarray:
        """Motor torque [N m], saturated at +-torque_limit_nm (this object's buffer)."""
        tau = self.pd_gravity(q, qd, q_ref, qd_ref, g)
        if self.friction_feedforward:
            tau += np.multiply(self.friction_share(qd_ref), tau_f_hat, out=self._feedforward)
        self.tau[:] = tau
        return clip_inplace(self.tau, -self._limit, self._limit)


class RBFController(PDController):
    """PD + gravity + adaptive RBF compensation of unmodeled dynamics (mostly friction).

    Weight bound: after each update W is projected onto ||W||_F <= weight_norm_max_nm, so
    a long run cannot diverge; tau_rbf = W phi is then bounded by that radius too.
    Uses |x - m|^2 = |x|^2 - 2 m.x + |m|^2 with |m|^2 precomputed (one matvec per step).
    """

    def __init__(self, params: PDParams = PDParams(), rbf: RBFParams = RBFParams()):
        super().__init__(params)
        self.rbf = rbf
        rng = np.random.default_rng(rbf.seed)
        lim = rbf.limits
        low = np.concatenate([lim.q_min_rad, -np.full(N_JOINTS, lim.velocity_limit_rad_s)])
        high = np.concatenate([lim.q_max_rad, np.full(N_JOINTS, lim.velocity_limit_rad_s)])
        self.centres = rng.uniform(low, high, size=(rbf.n_centres, 2 * N_JOINTS))
        self._w0 = rng.normal(0.0, rbf.weight_init_std_nm, size=(N_JOINTS, rbf.n_centres))
        self._inv_2b2 = 1.0 / (2.0 * rbf.width ** 2)
        # -|x - m|^2 / 2b^2 = (2 m / 2b^2) . x - |m|^2 / 2b^2 - |x|^2 / 2b^2
        self._centres_scaled = 2.0 * self._inv_2b2 * self.centres
        self._centres_sq_scaled = self._inv_2b2 * np.einsum('ij,ij->i', self.centres,
                                                            self.centres)
        self._lam = rbf.lam_per_s
        self._beta = rbf.learning_rate
        self._w_max_sq = rbf.weight_norm_max_nm ** 2
        self.W = np.empty_like(self._w0)
        self.phi = np.zeros(rbf.n_centres)
        self.tau_rbf = np.zeros(N_JOINTS)
        self._x = np.zeros(2 * N_JOINTS)
        self._dW = np.empty_like(self._w0)
        self.reset()

    def reset(self) -> None:
        """Weights back to their seeded random initial value."""
        super().reset()
        self.W[:] = self._w0
        self.tau_rbf[:] = 0.0

    def step(self, q, qd, q_ref, qd_ref, g, tau_f_hat, dt: float) -> np.ndarray:
        """Motor torque [N m]; adapts W with the tracking error of this step."""
        x, phi = self._x, self.phi
        np.concatenate((q, qd), out=x)
        np.dot(self._centres_scaled, x, out=phi)
        phi -= self._centres_sq_scaled
        phi -= (x @ x) * self._inv_2b2
        np.exp(phi, out=phi)
        np.dot(self.W, phi, out=self.tau_rbf)
        e = q_ref - q
        ed = qd_ref - qd
        s = (ed + self._lam * e) * (self._beta * dt)
        np.multiply.outer(s, phi, out=self._dW)
        self.W += self._dW
        norm_sq = np.vdot(self.W, self.W)
        if norm_sq > self._w_max_sq:
            self.W *= (self._w_max_sq / norm_sq) ** 0.5
        tau = self._kp * e + self._kd * ed + g + self.tau_rbf
        self.tau[:] = tau
        return clip_inplace(self.tau, -self._limit, self._limit)


class ZeroController(PDController):
    """Zero motor torque (the transparency baseline)."""

    def step(self, q, qd, q_ref, qd_ref, g, tau_f_hat, dt: float) -> np.ndarray:
        """Always 0 N m."""
        return self.tau


def make_controller(mode: str, pd: PDParams = PDParams(), rbf: RBFParams = RBFParams()):
    """Controller for `mode` in MODES; ValueError naming the mode otherwise."""
    if mode == 'zero':
        return ZeroController(pd)
    if mode == 'pd':
        return PDController(pd)
    if mode == 'pd_mo':
        return PDController(pd, friction_feedforward=True)
    if mode == 'rbf':
        return RBFController(pd, rbf)
    raise ValueError(f'mode: must be one of {MODES}, got {mode!r}')
