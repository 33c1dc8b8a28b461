"""Plant: energy balance, cuff spring forces, numerical stability of the 1 ms Euler loop."""

import numpy as np
import pytest
import reference_model as ref

from exo_teleop.core.friction import FrictionParams
from exo_teleop.core.plant import Plant, PlantParams

DT = 0.001
NO_FRICTION = FrictionParams(coulomb_nm=(0.0,) * 4, static_nm=(0.0,) * 4,
                             viscous_nm_s_rad=(0.0,) * 4)


def total_energy(plant):
    kinetic, potential = plant.energy()
    return kinetic + potential


def test_energy_balance_with_motor_work_and_friction():
    """E(T) - E(0) = int (tau_m - tau_f) . q' dt (within the Euler error) over 2 s."""
    plant = Plant(PlantParams())
    e0 = total_energy(plant)
    work_motor = work_friction = 0.0
    for k in range(2000):
        t = k * DT
        plant.sense()
        tau = plant.state.g + 3.0 * np.sin(2 * np.pi * t * np.array([0.5, 0.7, 0.9, 1.1]))
        qd = plant.qd.copy()
        plant.step(tau, DT)
        # work over the step with the Euler velocity at its end (consistent with the update)
        work_motor += tau @ qd * DT
        work_friction += plant.tau_f @ qd * DT
    delta = total_energy(plant) - e0
    assert work_friction > 0.1  # friction dissipated energy
    assert abs(delta - (work_motor - work_friction)) < 0.05 * (abs(work_motor) + work_friction)


def energy_drift(dt):
    plant = Plant(PlantParams(friction=NO_FRICTION))
    plant.reset(np.array([0.3, 0.8, 0.4, 1.0]))
    e0 = total_energy(plant)
    kinetic_max = 0.0
    for _ in range(int(round(1.0 / dt))):
        plant.sense()
        plant.step(np.zeros(4), dt)
        kinetic_max = max(kinetic_max, plant.energy()[0])
    return total_energy(plant) - e0, kinetic_max


def test_free_fall_without_friction_conserves_energy_to_first_order():
    """Explicit Euler: energy error small and proportional to dt (halves with dt/2)."""
    drift, kinetic_max = energy_drift(0.001)
    drift_half, _ = energy_drift(0.0005)
    assert kinetic_max > 0.1  # it really fell
    assert abs(drift) < 0.03 * kinetic_max
    assert 1.7 < drift / drift_half < 2.3


def test_cuff_spring_force_is_hand_computable():
    """Arm points = exo points + offset (|offset| = L0): no force; 1 cm further: 20 N."""
    plant = Plant(PlantParams())
    q = plant.q
    offset = np.array([0.0, 0.0, 0.05])
    exo_pts = np.stack([ref.point(q, 'elbow_ft'), ref.point(q, 'hand_ft')])
    plant.sense(exo_pts + offset, np.zeros((2, 3)))
    np.testing.assert_allclose(plant.f_elbow, 0.0, atol=1e-9)
    np.testing.assert_allclose(plant.f_hand, 0.0, atol=1e-9)
    plant.sense(exo_pts + 1.2 * offset, np.zeros((2, 3)))
    np.testing.assert_allclose(plant.f_hand, [0.0, 0.0, 2000.0 * 0.01], atol=1e-9)
    # damper: relative velocity 0.1 m/s along x -> D * 0.1 = 2 N
    plant.sense(exo_pts + offset, np.array([[0.1, 0, 0], [0.1, 0, 0]]))
    np.testing.assert_allclose(plant.f_elbow, [2.0, 0.0, 0.0], atol=1e-9)
    # interaction torque = J^T f, with the reference Jacobians
    J = ref.point_jacobian(q, *ref.POINTS['elbow_ft'])[:3]
    J2 = ref.point_jacobian(q, *ref.POINTS['hand_ft'])[:3]
    np.testing.assert_allclose(plant.tau_ext, J.T @ [2.0, 0, 0] + J2.T @ [2.0, 0, 0],
                               atol=1e-9)


def test_pd_hold_is_stable_with_the_armature():
    """Kd dt / I = 0.4 with 0.05 kg m^2 armature: the 1 ms PD loop holds the posture."""
    plant = Plant(PlantParams(friction=NO_FRICTION))
    q_goal = np.array([0.2, 0.5, -0.2, 0.9])
    for _ in range(3000):
        plant.sense()
        tau = 50.0 * (q_goal - plant.q) - 20.0 * plant.qd + plant.state.g
        plant.step(tau, DT)
    np.testing.assert_allclose(plant.q, q_goal, atol=1e-3)
    assert np.all(np.isfinite(plant.qd))


@pytest.mark.parametrize('case', ['default', 'no ramp, phases', 'random smooth motion'])
def test_single_sample_cuff_points_match_the_vectorized_path(case):
    """cuff_points_at (the mock's per-step path: scalar sinusoids, kinematics only) against
    the vectorized numpy path, inside and after the ramp, and for a prescribed motion."""
    from exo_teleop.core.human import HumanArm, HumanArmParams, random_smooth_motion
    from exo_teleop.core.model import ExoModel
    params = {'default': HumanArmParams(),
              'no ramp, phases': HumanArmParams(ramp_s=0.0, phase_rad=(0.3, -1.0, 2.0, 0.5)),
              'random smooth motion': HumanArmParams()}[case]
    motion = random_smooth_motion(params, seed=5) if case == 'random smooth motion' else None
    arm = HumanArm(ExoModel(), params, joint_motion=motion)
    t = np.array([0.37, 1.9, 3.3])
    pos, vel = arm.cuff_points(t)
    for k, tk in enumerate(t):
        p1, v1 = arm.cuff_points_at(float(tk))
        np.testing.assert_allclose(p1, pos[k], atol=1e-12)
        np.testing.assert_allclose(v1, vel[k], atol=1e-6)


@pytest.mark.parametrize('case', ['default', 'random smooth motion'])
def test_the_cuff_track_interpolates_exact_samples_within_10_nanometres(case):
    """CuffTrack (the mock's plant, 1 ms steps) against the exact cuff_points_at at every
    step of 2 s, inside the start's ramp and after it: 1e-8 m, 1e-6 m/s; one exact sample
    per 10 ms knot (201 for 2 s), not one per step; a jump back in time starts afresh."""
    from exo_teleop.core.human import CuffTrack, HumanArm, HumanArmParams, random_smooth_motion
    from exo_teleop.core.model import ExoModel
    params = HumanArmParams()
    motion = random_smooth_motion(params, seed=5) if case == 'random smooth motion' else None
    arm = HumanArm(ExoModel(), params, joint_motion=motion)
    track = CuffTrack(HumanArm(ExoModel(), params, joint_motion=motion), knot_s=0.01)
    worst_p = worst_v = 0.0
    for step in range(2000):
        t = 0.2 + step * 1e-3
        p, v = track.at(t)
        p_exact, v_exact = arm.cuff_points_at(t)
        worst_p = max(worst_p, np.abs(p - p_exact).max())
        worst_v = max(worst_v, np.abs(v - v_exact).max())
    assert worst_p < 1e-8 and worst_v < 1e-6, (worst_p, worst_v)
    assert track.exact_samples == 201
    p, v = track.at(0.5)
    np.testing.assert_allclose(p, arm.cuff_points_at(0.5)[0], atol=1e-9)
