"""Bowden-cable joint friction: Coulomb + Stribeck + viscous with Karnopp stick-slip.

Sign: tau_f is the friction torque in the dynamics
`M q'' + C q' + g = tau_motor + tau_ext - tau_f`, i.e. it opposes motion (tau_f . q' >= 0).
"""

import math
from dataclasses import dataclass

import numpy as np

from .tables import N_JOINTS, check_vector


@dataclass(frozen=True)
class FrictionParams:
    """Per-joint friction parameters (the simulation study's defaults, docs/simulation.md)."""

    coulomb_nm: tuple = (1.5,) * N_JOINTS  # Fc
    static_nm: tuple = (2.0,) * N_JOINTS  # Fs, break-away torque
    stribeck_velocity_rad_s: tuple = (0.05,) * N_JOINTS  # vs
    viscous_nm_s_rad: tuple = (0.8,) * N_JOINTS  # Fv

    def __post_init__(self):
        for name in ('coulomb_nm', 'static_nm', 'stribeck_velocity_rad_s', 'viscous_nm_s_rad'):
            arr = check_vector(name, getattr(self, name), N_JOINTS)
            if np.any(arr < 0.0) or (name == 'stribeck_velocity_rad_s' and np.any(arr == 0.0)):
                raise ValueError(f'{name}: must be {"> 0" if "stribeck" in name else ">= 0"}')
        if np.any(np.asarray(self.static_nm) < np.asarray(self.coulomb_nm)):
            raise ValueError('static_nm must be >= coulomb_nm for every joint')

    def scaled(self, factor: float) -> 'FrictionParams':
        """Coulomb, static and viscous friction times `factor` (>= 0); the same Stribeck
        velocity."""
        if not factor >= 0.0:
            raise ValueError(f'friction scale: must be >= 0, got {factor}')
        return FrictionParams(
            coulomb_nm=tuple(factor * v for v in self.coulomb_nm),
            static_nm=tuple(factor * v for v in self.static_nm),
            stribeck_velocity_rad_s=self.stribeck_velocity_rad_s,
            viscous_nm_s_rad=tuple(factor * v for v in self.viscous_nm_s_rad))


class KarnoppFriction:
    """Stick-slip friction for an explicit Euler step.

    Per joint: `stop` is the friction torque that would bring the joint to rest at the end of
    the step, given the free velocity `v_free` (no friction) and the effective inverse
    inertia `minv_diag` = diag(M^-1): stop = v_free / (minv_diag dt). If |stop| <= Fs the
    joint sticks and friction equals `stop`; otherwise it slides with
    sign(v_free) (Fc + (Fs - Fc) exp(-(v/vs)^2)) + Fv v.
    """

    def __init__(self, params: FrictionParams = FrictionParams()):
        self.params = params
        self._fc = np.asarray(params.coulomb_nm, dtype=float)
        self._fs = np.asarray(params.static_nm, dtype=float)
        self._fs_minus_fc = self._fs - self._fc
        self._minus_inv_vs2 = -1.0 / np.asarray(params.stribeck_velocity_rad_s, dtype=float) ** 2
        self._fv = np.asarray(params.viscous_nm_s_rad, dtype=float)
        self.stuck = np.zeros(N_JOINTS, dtype=bool)
        # per-joint loop in plain floats: 3x cheaper than numpy on 4-vectors
        self._fc_list, self._fs_list = self._fc.tolist(), self._fs.tolist()
        self._dfs_list, self._fv_list = self._fs_minus_fc.tolist(), self._fv.tolist()
        self._minus_inv_vs2_list = self._minus_inv_vs2.tolist()
        self._out = [0.0] * N_JOINTS

    def torque(self, v: np.ndarray, v_free: np.ndarray, minv_diag: np.ndarray,
               dt: float) -> np.ndarray:
        """Friction torque [N m] for velocity v [rad/s] and free end-of-step velocity v_free."""
        out = self._out
        for i, (vi, vf, minv) in enumerate(zip(v.tolist(), v_free.tolist(),
                                               minv_diag.tolist(), strict=True)):
            stop = vf / (minv * dt)
            stuck = abs(stop) <= self._fs_list[i]
            self.stuck[i] = stuck
            if stuck:
                out[i] = stop
            else:
                out[i] = (math.copysign(self._fc_list[i] + self._dfs_list[i]
                                        * math.exp(vi * vi * self._minus_inv_vs2_list[i]), vf)
                          + self._fv_list[i] * vi)
        return np.array(out)

    def kinetic(self, v: np.ndarray) -> np.ndarray:
        """Sliding friction torque [N m] at velocity v (the static curve, for plots and tests)."""
        return (np.sign(v) * (self._fc + self._fs_minus_fc * np.exp(v * v * self._minus_inv_vs2))
                + self._fv * v)
