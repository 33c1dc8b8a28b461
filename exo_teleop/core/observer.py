"""Momentum observer (paper eq. 2-3), discrete, with the friction split of eq. 4.

With the package's sign convention `M q'' + C q' + g = tau_m + tau_d`, tau_d = tau_ext - tau_f,
the generalized momentum p = M q' obeys p' = tau_m + C^T q' - g + tau_d, and the residual

    r_k = K_I (p_k - p_0 - sum_{j<=k} (tau_m,j + C_j^T q'_j - g_j + r_{j-1}) dt)

is a first-order low-pass (time constant 1/K_I) of tau_d. With tau_ext measured by the F/T
sensors, the friction estimate is tau_f_hat = tau_ext_FT - r (docs/model.md).
"""

from dataclasses import dataclass

import numpy as np

from .tables import N_JOINTS, check_vector


@dataclass(frozen=True)
class ObserverParams:
    """K_I [1/s], diagonal (paper Table IV: 15)."""

    gain_per_s: tuple = (15.0,) * N_JOINTS

    def __post_init__(self):
        gain = check_vector('gain_per_s', self.gain_per_s, N_JOINTS)
        if np.any(gain <= 0.0):
            raise ValueError(f'gain_per_s: must be > 0, got {gain.tolist()}')


class MomentumObserver:
    """Residual r [N m] (estimate of tau_ext - tau_f) and friction estimate tau_f_hat [N m]."""

    def __init__(self, params: ObserverParams = ObserverParams()):
        self.params = params
        self._gain = np.asarray(params.gain_per_s, dtype=float)
        self.r = np.zeros(N_JOINTS)
        self.tau_f_hat = np.zeros(N_JOINTS)
        self._p0 = np.zeros(N_JOINTS)
        self._integral = np.zeros(N_JOINTS)
        self._p = np.zeros(N_JOINTS)
        self._drift = np.zeros(N_JOINTS)
        self._started = False

    def reset(self) -> None:
        """Forget the history: the next step takes its momentum as p_0."""
        self.r[:] = 0.0
        self.tau_f_hat[:] = 0.0
        self._integral[:] = 0.0
        self._started = False

    def step(self, qd: np.ndarray, tau_motor: np.ndarray, M: np.ndarray, CTqd: np.ndarray,
             g: np.ndarray, tau_ext_ft: np.ndarray, dt: float) -> np.ndarray:
        """Advance to the current sample and return r [N m].

        qd [rad/s], M (incl. armature), C^T q' and g are the current sample's; tau_motor [N m]
        is the torque applied since the previous call; tau_ext_ft [N m] is eq. (4) from the
        F/T sensors. The sum uses the previous sample's C^T q' - g + r (explicit Euler).
        """
        np.dot(M, qd, out=self._p)
        if self._started:
            self._integral += (tau_motor + self._drift) * dt
        else:
            self._p0[:] = self._p
            self._started = True
        np.multiply(self._gain, self._p - self._p0 - self._integral, out=self.r)
        np.subtract(tau_ext_ft, self.r, out=self.tau_f_hat)
        self._drift = CTqd - g + self.r
        return self.r
