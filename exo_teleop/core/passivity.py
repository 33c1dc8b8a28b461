"""Time-domain passivity of a delayed two-port channel (Ryu-Hannaford PO/PC, TDPN style).

Power is counted positive *into the channel*:
- leader port:   P_L = F_L . v_l, F_L the force the channel applies against the leader
                 (the displayed wrench, resisting the leader's motion when positive);
- follower port: P_R = -F_R . v_sd, v_sd the velocity the channel commands to the follower,
                 F_R the contact force returned (the environment pushing back).
Each side keeps E_in (energy put into the channel at its port) and E_out (energy the
channel delivered at its port); both sums only grow. A side sends its E_in with its data;
the other side observes PO = E_in_remote(delayed) - E_out_local + E_diss_local and, when
PO < 0 (the channel produced energy), dissipates it at once:
- leader (impedance causality, v in -> F out): series damping F_L += alpha v_l;
- follower (admittance causality, F in -> v out): v_sd -= beta F_prev.
(Ryu and Hannaford's time-domain passivity control.) Damping is capped; what could not be
dissipated stays in the deficit and is dissipated later. Below min_speed_sq the controller waits.
"""

from dataclasses import dataclass

import numpy as np

from .tables import check_positive


@dataclass(frozen=True)
class PassivityParams:
    """Limits of the passivity controllers."""

    max_damping: float = 200.0  # alpha, beta cap [N s/m or equivalent]
    min_speed_sq: float = 1e-6  # |v|^2 (|F|^2 for the follower) below which the PC waits

    def __post_init__(self):
        check_positive('max_damping', self.max_damping)
        check_positive('min_speed_sq', self.min_speed_sq)


class PortEnergy:
    """E_in, E_out [J] of one port, E_diss [J] of its passivity controller."""

    def __init__(self):
        self.e_in = 0.0
        self.e_out = 0.0
        self.e_diss = 0.0

    def reset(self) -> None:
        self.e_in = self.e_out = self.e_diss = 0.0

    def add(self, power_w: float, dt: float) -> None:
        """Book one sample of port power (positive = into the channel)."""
        if power_w > 0.0:
            self.e_in += power_w * dt
        else:
            self.e_out -= power_w * dt

    def observed(self, e_in_remote: float) -> float:
        """PO [J]: >= 0 while the channel has not produced energy at this port."""
        return e_in_remote - self.e_out + self.e_diss


class LeaderPassivity:
    """Leader-side PO/PC: `step(F_L, v_l, e_in_remote, dt) -> F_L'` (arrays, same shape).

    e_in_remote None = one-port: the leader observes its own port only,
    PO = sum F_L . v_l dt + E_diss (everything behind the port, delay included, is one
    network), which needs nothing from the remote robot.
    """

    def __init__(self, params: PassivityParams = PassivityParams()):
        self.params = params
        self.energy = PortEnergy()
        self.alpha = 0.0
        self.po = 0.0

    def reset(self) -> None:
        self.energy.reset()
        self.alpha = self.po = 0.0

    def step(self, force, velocity, e_in_remote: float | None, dt: float) -> np.ndarray:
        f = np.asarray(force, dtype=float)
        v = np.asarray(velocity, dtype=float)
        self.energy.add(float(f @ v), dt)
        if e_in_remote is None:
            e_in_remote = self.energy.e_in
        self.po = self.energy.observed(e_in_remote)
        self.alpha = 0.0
        v_sq = float(v @ v)
        if self.po < 0.0 and v_sq > self.params.min_speed_sq:
            self.alpha = min(-self.po / (dt * v_sq), self.params.max_damping)
            self.energy.e_diss += dt * self.alpha * v_sq
            self.po = self.energy.observed(e_in_remote)
        return f + self.alpha * v


class FollowerPassivity:
    """Follower-side PO/PC: `step(v_sd, F_prev, e_in_remote, dt) -> v_sd'`.

    F_prev is the contact force of the previous sample (breaks the algebraic loop); the
    port power uses the corrected velocity and that force.
    """

    def __init__(self, params: PassivityParams = PassivityParams()):
        self.params = params
        self.energy = PortEnergy()
        self.beta = 0.0
        self.po = 0.0

    def reset(self) -> None:
        self.energy.reset()
        self.beta = self.po = 0.0

    def step(self, velocity, force_prev, e_in_remote: float, dt: float) -> np.ndarray:
        v = np.asarray(velocity, dtype=float)
        f = np.asarray(force_prev, dtype=float)
        self.energy.add(float(-f @ v), dt)
        self.po = self.energy.observed(e_in_remote)
        self.beta = 0.0
        f_sq = float(f @ f)
        if self.po < 0.0 and f_sq > self.params.min_speed_sq:
            self.beta = min(-self.po / (dt * f_sq), self.params.max_damping)
            self.energy.e_diss += dt * self.beta * f_sq
            self.po = self.energy.observed(e_in_remote)
        return v - self.beta * f
