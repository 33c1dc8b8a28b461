"""Commissioning a rig against the model: which joint each motor moves, and which way.

A motor mounted the other way round reverses both its torque and its encoder, so a pulse on
it moves its own reading the commanded way; a pair of motors on each other's joints moves
each reading as its own motor commands. Neither shows in the motor's signals alone. What
shows is the physics the reading then obeys: gravity pulls the joint the other way, its
inertia and friction are another joint's. So the response to a pulse pair is compared with
the model (core/plant.py, arm detached: nobody wears the rig) under each wiring hypothesis:

- `as configured`;
- `reversed`: the motor turns the other way round (q_read - z = -(q - z) on that joint);
- `on joint j`: the motor and joint j's are on each other's joints.

In read coordinates q_read = z + P (q - z) and tau = P^T tau_cmd, with P a signed
permutation and z the zero offsets (the posture at which the motors were zeroed). A
hypothesis whose prediction is not distinguishable from `as configured` at this posture
(a joint without gravity load, say) is reported as not observable.
"""

from dataclasses import dataclass

import numpy as np

from .plant import Plant, PlantParams
from .tables import JOINT_NAMES, N_JOINTS, check_positive

SIM_DT_S = 0.001
MODEL = PlantParams()  # the model a rig is judged against (the simulation study's)


@dataclass(frozen=True)
class PulseParams:
    """One joint's pulse pair: +torque for pulse_s, rest (firmware damping) for rest_s, then
    -torque for pulse_s and rest again. No gravity compensation: the posture is held by the
    rig's friction (Bowden cables), and gravity is what tells the hypotheses apart."""

    torque_nm: float = 2.5
    pulse_s: float = 0.1
    rest_s: float = 0.4
    rest_damping_nm_s_rad: float = 1.0  # MIT kd at the joint while resting

    def __post_init__(self):
        for name in ('torque_nm', 'pulse_s', 'rest_s'):
            check_positive(name, getattr(self, name))
        check_positive('rest_damping_nm_s_rad', self.rest_damping_nm_s_rad, allow_zero=True)

    @property
    def duration_s(self) -> float:
        return 2.0 * (self.pulse_s + self.rest_s)

    def torque_at(self, t_s: float) -> float:
        """The pulse's torque [N m] at t_s from its start (0 while resting)."""
        half = self.pulse_s + self.rest_s
        if 0.0 <= t_s < self.pulse_s:
            return self.torque_nm
        if half <= t_s < half + self.pulse_s:
            return -self.torque_nm
        return 0.0


def hypotheses(joint: int) -> dict[str, np.ndarray]:
    """{label: P} of the wirings tested for `joint` (index in chain order)."""
    out = {'as configured': np.eye(N_JOINTS), 'reversed': np.eye(N_JOINTS)}
    out['reversed'][joint, joint] = -1.0
    for other in range(N_JOINTS):
        if other != joint:
            swap = np.eye(N_JOINTS)
            swap[[joint, other]] = swap[[other, joint]]
            out[f'on {JOINT_NAMES[other]}'] = swap
    return out


def simulate_pulse(q_read0: np.ndarray, zero_rad: np.ndarray, joint: int, pulse: PulseParams,
                   wiring: np.ndarray, plant_params: PlantParams = MODEL,
                   sample_s: np.ndarray | None = None) -> np.ndarray:
    """The readings (len(sample_s), N_JOINTS) [rad] the pulse pair on `joint` gives if the rig
    is wired as `wiring` (P above), from the reading q_read0 at rest."""
    plant = Plant(plant_params)
    z = np.asarray(zero_rad, dtype=float)
    plant.reset(z + wiring.T @ (np.asarray(q_read0, dtype=float) - z))
    times = np.arange(0.0, pulse.duration_s, 0.005) if sample_s is None else sample_s
    out = np.empty((len(times), N_JOINTS))
    t, k = 0.0, 0
    cmd = np.zeros(N_JOINTS)
    while k < len(times):
        while k < len(times) and times[k] <= t + 1e-12:
            out[k] = z + wiring @ (plant.q - z)
            k += 1
        torque = pulse.torque_at(t)
        cmd[:] = 0.0
        if torque:
            cmd[joint] = torque
        else:
            qd_read = wiring @ plant.qd
            cmd[joint] = -pulse.rest_damping_nm_s_rad * qd_read[joint]
        plant.sense()
        plant.step(wiring.T @ cmd, SIM_DT_S)
        t += SIM_DT_S
    return out


@dataclass(frozen=True)
class Verdict:
    """The best wiring for one joint's pulse pair, with the errors [rad RMS] of each."""

    joint: str
    best: str
    rms_rad: dict
    excursion_rad: float  # the measured reading's largest distance from its start
    predicted_excursion_rad: float  # the same, predicted as configured
    observable: dict  # {hypothesis: whether its prediction differs from `as configured`}

    @property
    def passed(self) -> bool:
        return self.best == 'as configured'


def judge_pulse(joint: int, t_s: np.ndarray, q_read: np.ndarray, zero_rad: np.ndarray,
                pulse: PulseParams, plant_params: PlantParams = MODEL,
                margin_rad: float = 0.01) -> Verdict:
    """Which wiring explains the measured readings q_read (len(t_s), N_JOINTS) of a pulse pair
    on `joint` (t_s from the pulse's start) best. Another wiring wins only when it explains
    them better than `as configured` by margin_rad RMS and by a factor 2."""
    q_read = np.asarray(q_read, dtype=float)
    predictions = {label: simulate_pulse(q_read[0], zero_rad, joint, pulse, wiring,
                                         plant_params, t_s)
                   for label, wiring in hypotheses(joint).items()}
    rms = {label: float(np.sqrt(np.mean((pred[:, joint] - q_read[:, joint]) ** 2)))
           for label, pred in predictions.items()}
    configured = predictions['as configured'][:, joint]
    observable = {label: bool(np.sqrt(np.mean((pred[:, joint] - configured) ** 2)) > margin_rad)
                  for label, pred in predictions.items() if label != 'as configured'}
    best = min(rms, key=rms.get)
    if best != 'as configured' and not (rms['as configured'] - rms[best] > margin_rad
                                        and rms['as configured'] > 2.0 * rms[best]):
        best = 'as configured'
    return Verdict(JOINT_NAMES[joint], best, rms,
                   float(np.max(np.abs(q_read[:, joint] - q_read[0, joint]))),
                   float(np.max(np.abs(configured - configured[0]))), observable)


def gravity_torque(model_state, q_rad: np.ndarray) -> np.ndarray:
    """g(q) [N m] (a copy): the torque that holds the rig still at q."""
    return np.array(model_state.update(np.asarray(q_rad, dtype=float), np.zeros(N_JOINTS),
                                       coriolis=False).g)
