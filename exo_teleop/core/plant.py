"""The simulated exoskeleton: rigid-body model + reflected actuator inertia + Bowden friction,
coupled to the human arm by spring-damper cuffs. Explicit Euler, step-wise.

Dynamics (docs/model.md): `(M + armature) q'' + C q' + g = tau_motor + tau_ext - tau_f`,
tau_ext = J_elbow_lin^T f_elbow + J_hand_lin^T f_hand, with f the cuff force that the arm
applies on the exoskeleton at the sensor point (exo_base axes): the F/T readings.

Use: `sense(arm_pos, arm_vel)` evaluates everything at the current (q, q') and time (what the
sensors read, what a controller sees), then `step(tau_motor, dt)` advances one Euler step.
"""

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .friction import FrictionParams, KarnoppFriction
from .model import ExoModel, ModelParams
from .tables import N_JOINTS, check_positive, check_vector, home_posture


@dataclass(frozen=True)
class PlantParams:
    """Simulation plant parameters (the simulation study's defaults, docs/simulation.md)."""

    model: ModelParams = field(default_factory=lambda: ModelParams(armature_kgm2=(0.05,) * 4))
    friction: FrictionParams = field(default_factory=FrictionParams)
    cuff_stiffness_n_m: float = 2000.0  # K of each cuff spring
    cuff_damping_n_s_m: float = 20.0  # D of each cuff (on the relative velocity vector)
    cuff_free_length_m: float = 0.05  # = shoulder offset distance
    coriolis: bool = True  # the paper neglects Coriolis/centrifugal terms; on by default
    q0_rad: tuple = field(default_factory=home_posture)  # initial posture

    def __post_init__(self):
        check_positive('cuff_stiffness_n_m', self.cuff_stiffness_n_m, allow_zero=True)
        check_positive('cuff_damping_n_s_m', self.cuff_damping_n_s_m, allow_zero=True)
        check_positive('cuff_free_length_m', self.cuff_free_length_m, allow_zero=True)
        check_vector('q0_rad', self.q0_rad, N_JOINTS)


class Plant:
    """Exoskeleton + cuffs. State q [rad], qd [rad/s]; ground truth in attributes."""

    def __init__(self, params: PlantParams = PlantParams(), exo: ExoModel | None = None):
        self.params = params
        self.exo = exo or ExoModel(params.model)
        self.state = self.exo.state()  # terms at the current (q, qd) after sense()
        self.friction = KarnoppFriction(params.friction)
        self.q = np.zeros(N_JOINTS)
        self.qd = np.zeros(N_JOINTS)
        self.f_cuffs = np.zeros((2, 3))  # [N] force of the arm on the exo [elbow, hand]
        self.f_elbow = self.f_cuffs[0]  # views
        self.f_hand = self.f_cuffs[1]
        self.tau_ext = np.zeros(N_JOINTS)  # [N m] true human torque
        self.tau_f = np.zeros(N_JOINTS)  # [N m] true friction of the last step
        self._tau_net = np.zeros(N_JOINTS)
        self._k = params.cuff_stiffness_n_m
        self._d = params.cuff_damping_n_s_m
        self._l0 = params.cuff_free_length_m
        self.reset()

    def reset(self, q0: np.ndarray | None = None) -> None:
        """Back to rest at q0 (default params.q0_rad)."""
        self.q[:] = self.params.q0_rad if q0 is None else q0
        self.qd[:] = 0.0
        self.f_cuffs[:] = 0.0
        self.tau_ext[:] = 0.0
        self.tau_f[:] = 0.0

    def sense(self, arm_pos: np.ndarray | None = None,
              arm_vel: np.ndarray | None = None) -> None:
        """Evaluate the model and the cuff forces at the current state.

        arm_pos, arm_vel: (2, 3) arm cuff points [elbow, hand] in exo_base [m], [m/s];
        None = arm detached (no interaction). Cuff force on the exoskeleton:
        K (|d| - L0) d / |d| + D (v_arm - v_exo), d = arm point - exo point.
        """
        st = self.state.update(self.q, self.qd, self.params.coriolis)
        if arm_pos is None:
            self.f_cuffs[:] = 0.0
            self.tau_ext[:] = 0.0
            return
        # Per cuff, scalar math (6 numbers: 5x cheaper than numpy calls on arrays this small)
        v_exo = (st.J_lin @ self.qd).tolist()
        exo_pos = st.p_elbow.tolist() + st.p_hand.tolist()
        pos, vel = arm_pos.ravel().tolist(), arm_vel.ravel().tolist()
        forces = [0.0] * 6
        for c in (0, 3):
            dx = pos[c] - exo_pos[c]
            dy = pos[c + 1] - exo_pos[c + 1]
            dz = pos[c + 2] - exo_pos[c + 2]
            dist = max(math.sqrt(dx * dx + dy * dy + dz * dz), 1e-12)
            spring = self._k * (dist - self._l0) / dist
            forces[c] = spring * dx + self._d * (vel[c] - v_exo[c])
            forces[c + 1] = spring * dy + self._d * (vel[c + 1] - v_exo[c + 1])
            forces[c + 2] = spring * dz + self._d * (vel[c + 2] - v_exo[c + 2])
        f = self.f_cuffs.reshape(6)
        f[:] = forces
        np.dot(f, st.J_lin, out=self.tau_ext)

    def step(self, tau_motor: np.ndarray, dt: float) -> None:
        """One explicit Euler step with motor torque tau_motor [N m], after sense()."""
        st = self.state
        Minv = pin.computeMinverse(self.exo.model, st.data, self.q)
        tau_net = self._tau_net
        np.subtract(tau_motor, st.g, out=tau_net)
        tau_net += self.tau_ext
        if self.params.coriolis:
            tau_net -= st.Cqd
        a_free = Minv @ tau_net
        v_free = self.qd + a_free * dt
        self.tau_f[:] = self.friction.torque(self.qd, v_free, Minv.diagonal(), dt)
        a_free -= Minv @ self.tau_f
        self.q += self.qd * dt
        self.qd += a_free * dt

    def energy(self) -> tuple[float, float]:
        """(kinetic, potential) energy [J] of the exoskeleton at the current state."""
        M = self.state.update(self.q, self.qd).M
        return 0.5 * float(self.qd @ M @ self.qd), self.state.potential_energy(self.q)
