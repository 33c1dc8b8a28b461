"""Commissioning against the model: the pulse simulation obeys the closed-form start of
motion, a reversed or swapped wiring is simulated as the physics of that wiring, and a
hypothesis that gravity cannot tell apart is reported as not observable."""

import numpy as np
import pinocchio as pin

from exo_teleop.core.commissioning import PulseParams, hypotheses, judge_pulse, simulate_pulse
from exo_teleop.core.friction import FrictionParams
from exo_teleop.core.plant import Plant, PlantParams

POSTURE = np.array([0.3, 0.8, 0.6, 1.2])
FRICTIONLESS = PlantParams(friction=FrictionParams(
    coulomb_nm=(0.0,) * 4, static_nm=(0.0,) * 4, viscous_nm_s_rad=(0.0,) * 4), coriolis=False)
PULSE = PulseParams(torque_nm=2.0, pulse_s=0.1, rest_s=0.2)


def closed_form_start(joint: int, wiring: np.ndarray, t_s: float) -> np.ndarray:
    """The readings after t_s from rest, frictionless: q = q0 + 1/2 M^-1 (tau - g) t^2 in true
    coordinates (M with the armature, from pinocchio's CRBA), read through the wiring."""
    model = Plant(FRICTIONLESS).exo.model
    data = model.createData()
    q_true = POSTURE + wiring.T @ (POSTURE - POSTURE)
    M = pin.crba(model, data, q_true)
    M = np.triu(M) + np.triu(M, 1).T
    g = pin.computeGeneralizedGravity(model, data, q_true)
    command = np.zeros(4)
    command[joint] = PULSE.torque_nm
    accel = np.linalg.solve(M, wiring.T @ command - g)
    return POSTURE + wiring @ (0.5 * accel * t_s ** 2)


def test_pulse_start_follows_newton_for_each_wiring():
    t_s = 0.02  # small: M and g still those of the start
    for joint in range(4):
        for label, wiring in hypotheses(joint).items():
            got = simulate_pulse(POSTURE, POSTURE, joint, PULSE, wiring, FRICTIONLESS,
                                 np.array([0.0, t_s]))[1]
            want = closed_form_start(joint, wiring, t_s)
            assert np.allclose(got - POSTURE, want - POSTURE, rtol=0.05, atol=2e-5), \
                (joint, label, got - POSTURE, want - POSTURE)


def test_reversed_reading_moves_the_commanded_way_with_gravity_mirrored():
    """Torque and encoder both reversed: a push moves the reading the commanded way, so only
    gravity tells (shoulder_3 is loaded at this posture: g > 0 holds it up)."""
    t_s = np.array([0.0, 0.02])
    wiring = hypotheses(2)['reversed']
    read = simulate_pulse(POSTURE, POSTURE, 2, PULSE, wiring, FRICTIONLESS, t_s)[1]
    plain = simulate_pulse(POSTURE, POSTURE, 2, PULSE, np.eye(4), FRICTIONLESS, t_s)[1]
    assert read[2] > POSTURE[2] and plain[2] > POSTURE[2]
    assert read[2] - POSTURE[2] > 2.0 * (plain[2] - POSTURE[2])  # gravity helps, not opposes


def test_no_gravity_load_means_reversal_not_observable():
    """shoulder_1's axis is vertical (no gravity torque at any posture), so a reversed motor
    1 reads like a correct one; shoulder_3 at this posture carries the forearm."""
    model = Plant().exo.model
    data = model.createData()
    for q in np.random.default_rng(3).uniform(-1.0, 1.0, (20, 4)):
        assert abs(pin.computeGeneralizedGravity(model, data, q)[0]) < 1e-9
    times = np.arange(0.0, PulseParams().duration_s, 0.005)
    for joint, observable in ((0, False), (2, True)):
        readings = simulate_pulse(POSTURE, POSTURE, joint, PulseParams(), np.eye(4),
                                  sample_s=times)
        verdict = judge_pulse(joint, times, readings, POSTURE, PulseParams())
        assert verdict.passed and verdict.observable['reversed'] is observable
