"""Joint-space admittance reference (paper eq. 6).

    M_d e'' + D_d e' + K_d e = tau_ext,   e = q_ref - q_0

q_0 is the anchor posture (K_d = 0: free transparency mode, q_0 irrelevant). Semi-implicit
Euler at the loop rate; q_ref' is clamped to the speed limit and q_ref to the joint limits
(at a limit the velocity component pushing outwards is zeroed). tau_ext is the human's torque
(docs/model.md), so a positive torque moves the reference in the positive direction.
"""

from dataclasses import dataclass, field

import numpy as np

from .tables import N_JOINTS, JointLimits, check_vector, default_limits


@dataclass(frozen=True)
class AdmittanceParams:
    """Desired inertia [kg m^2], damping [N m s/rad], stiffness [N m/rad] per joint."""

    inertia_kgm2: tuple = (0.2,) * N_JOINTS  # M_d > 0
    damping_nm_s_rad: tuple = (1.0,) * N_JOINTS  # D_d > 0
    stiffness_nm_rad: tuple = (0.0,) * N_JOINTS  # K_d >= 0
    limits: JointLimits = field(default_factory=default_limits)

    def __post_init__(self):
        for name, strict in (('inertia_kgm2', True), ('damping_nm_s_rad', True),
                             ('stiffness_nm_rad', False)):
            arr = check_vector(name, getattr(self, name), N_JOINTS)
            if np.any(arr <= 0.0) if strict else np.any(arr < 0.0):
                raise ValueError(f'{name}: must be {"> 0" if strict else ">= 0"}, '
                                 f'got {arr.tolist()}')


class Admittance:
    """Reference generator: tau_ext [N m] in, (q_ref [rad], q_ref' [rad/s]) out."""

    def __init__(self, params: AdmittanceParams = AdmittanceParams()):
        self.params = params
        self._m = np.asarray(params.inertia_kgm2, dtype=float)
        self._d = np.asarray(params.damping_nm_s_rad, dtype=float)
        self._k = np.asarray(params.stiffness_nm_rad, dtype=float)
        self._q_min = params.limits.q_min_rad
        self._q_max = params.limits.q_max_rad
        self._v_max = params.limits.velocity_limit_rad_s
        self._m_list, self._d_list, self._k_list = (self._m.tolist(), self._d.tolist(),
                                                    self._k.tolist())
        self._q_min_list, self._q_max_list = self._q_min.tolist(), self._q_max.tolist()
        self.q_anchor = np.array(params.limits.q_home_rad, dtype=float)
        self.q_ref = self.q_anchor.copy()
        self.qd_ref = np.zeros(N_JOINTS)
        self.reset(self.q_anchor)

    def reset(self, q_now: np.ndarray, q_anchor: np.ndarray | None = None) -> None:
        """Start at rest at the measured posture; anchor q_0 = q_anchor (default: q_now)."""
        self.q_ref[:] = np.clip(q_now, self._q_min, self._q_max)
        self.q_anchor[:] = self.q_ref if q_anchor is None else q_anchor
        self.qd_ref[:] = 0.0
        self._q_list, self._qd_list = self.q_ref.tolist(), self.qd_ref.tolist()
        self._anchor_list = self.q_anchor.tolist()

    def set_state(self, q_ref: np.ndarray, qd_ref: np.ndarray, q_anchor: np.ndarray) -> None:
        """Continue from a given reference state (e.g. another Admittance's, after a change of
        M_d, D_d or K_d)."""
        self.reset(q_ref, q_anchor)
        self.qd_ref[:] = qd_ref
        self._qd_list = self.qd_ref.tolist()

    def step(self, tau_ext: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance one step; returns this object's (q_ref, qd_ref) buffers."""
        q_ref, qd_ref = self._q_list, self._qd_list
        v_max = self._v_max
        for i, tau in enumerate(tau_ext.tolist()):  # plain floats: 3x cheaper on 4 joints
            e = q_ref[i] - self._anchor_list[i]
            qdd = (tau - self._d_list[i] * qd_ref[i] - self._k_list[i] * e) / self._m_list[i]
            v = min(max(qd_ref[i] + qdd * dt, -v_max), v_max)
            q = q_ref[i] + v * dt
            if q < self._q_min_list[i]:
                q, v = self._q_min_list[i], max(v, 0.0)
            elif q > self._q_max_list[i]:
                q, v = self._q_max_list[i], min(v, 0.0)
            q_ref[i], qd_ref[i] = q, v
        self.q_ref[:] = q_ref
        self.qd_ref[:] = qd_ref
        return self.q_ref, self.qd_ref
