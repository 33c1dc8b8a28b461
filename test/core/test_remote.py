"""The simulated follower (core/remote.py) against closed-form mechanics: its free step
response, its rest against a wall, and the wall's force only inside it."""

import numpy as np
import pytest

from exo_teleop.core.remote import FollowerParams, PointFollower

DT_S = 1e-3  # remote_sim's cycle at 1 kHz


def run(follower: PointFollower, x_ref, seconds: float) -> list:
    """Positions [m] after each cycle, the target held at x_ref (at rest)."""
    out = []
    for _ in range(int(round(seconds / DT_S))):
        follower.step(x_ref, np.zeros(3), DT_S)
        out.append(follower.x.copy())
    return out


def test_free_step_response_is_the_damped_oscillator_of_m_d_k():
    # m x'' + D x' + K x = K r, from rest at 0, r = 1 cm along x: underdamped,
    # x(t) = r (1 - e^(-z w t) (cos(wd t) + z w / wd sin(wd t)))
    p = FollowerParams(mass_kg=2.0, stiffness_n_m=1000.0, damping_n_s_m=40.0)
    follower = PointFollower(p)
    follower.reset(np.zeros(3))
    r = 0.01
    xs = np.array(run(follower, [r, 0.0, 0.0], 0.5))
    t = DT_S * np.arange(1, len(xs) + 1)
    w = np.sqrt(p.stiffness_n_m / p.mass_kg)
    z = p.damping_n_s_m / (2.0 * np.sqrt(p.stiffness_n_m * p.mass_kg))
    wd = w * np.sqrt(1.0 - z * z)
    exact = r * (1.0 - np.exp(-z * w * t) * (np.cos(wd * t) + z * w / wd * np.sin(wd * t)))
    # explicit Euler in 0.1 ms substeps: within 1 % of the step everywhere
    np.testing.assert_allclose(xs[:, 0], exact, rtol=0, atol=0.01 * r)
    assert xs[:, 0].max() > 1.2 * r  # it overshoots (z = 0.45), as the closed form does
    np.testing.assert_array_equal(xs[:, 1:], 0.0)
    np.testing.assert_array_equal(follower.f_wall, 0.0)  # no wall anywhere near


def test_held_into_a_wall_it_rests_where_the_two_springs_balance():
    # wall at z = -1 mm, normal -z (into the wall, downwards); the target 5 mm below the
    # surface pulls with K, the wall pushes back with k_wall: K (d - e) = k_wall e, e the
    # depth at rest, d the target's depth
    p = FollowerParams(mass_kg=0.5, stiffness_n_m=1000.0, damping_n_s_m=40.0,
                       wall_point_m=(0.0, 0.0, -0.001), wall_normal=(0.0, 0.0, -1.0),
                       wall_stiffness_n_m=4000.0, wall_damping_n_s_m=5.0)
    follower = PointFollower(p)
    follower.reset(np.zeros(3))
    d = 0.005
    run(follower, [0.0, 0.0, -0.001 - d], 3.0)
    e = p.stiffness_n_m * d / (p.stiffness_n_m + p.wall_stiffness_n_m)
    assert -0.001 - follower.x[2] == pytest.approx(e, rel=1e-6)
    # the wall's force on the tool: k_wall e, out of the wall (+z), nothing sideways
    np.testing.assert_allclose(follower.f_wall, [0.0, 0.0, p.wall_stiffness_n_m * e],
                               rtol=1e-6, atol=1e-9)


def test_the_wall_pushes_only_inside_and_its_damping_only_there():
    p = FollowerParams(wall_point_m=(0.1, 0.0, 0.0), wall_normal=(2.0, 0.0, 0.0),
                       wall_stiffness_n_m=1000.0, wall_damping_n_s_m=10.0)
    follower = PointFollower(p)
    follower.reset([0.099, 0.0, 0.0])  # 1 mm before the surface
    follower.v[:] = (0.5, 0.0, 0.0)
    np.testing.assert_array_equal(follower.wall_force(), 0.0)
    follower.x[:] = (0.102, 0.0, 0.0)  # 2 mm in, moving in at 0.5 m/s
    # -(k e + c n.v) n with the unit normal: -(1000 * 0.002 + 10 * 0.5) = -7 N along x
    np.testing.assert_allclose(follower.wall_force(), [-7.0, 0.0, 0.0], atol=1e-12)
