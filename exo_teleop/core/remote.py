"""A simulated follower: a point robot under impedance control touching a virtual wall.

    m x'' = K (x_ref - x) + D (v_ref - v) + f_wall,   f_wall = -k_wall max(n.(x - p_wall), 0) n
                                                               - d_wall n (n.v) (inside only)

n is the wall's unit normal pointing into the wall, p_wall a point of its surface; f_wall
is the force the wall applies on the tool (what its F/T sensor would read) [N], in the
world frame of the follower. Explicit Euler in substeps.
"""

from dataclasses import dataclass

import numpy as np

from .tables import check_positive, check_vector


@dataclass(frozen=True)
class FollowerParams:
    """Point follower and wall (SI units)."""

    mass_kg: float = 2.0
    stiffness_n_m: float = 1000.0
    damping_n_s_m: float = 40.0
    wall_point_m: tuple = (0.0, 0.0, 10.0)  # far away: no contact
    wall_normal: tuple = (0.0, 0.0, 1.0)
    wall_stiffness_n_m: float = 2000.0
    wall_damping_n_s_m: float = 0.0

    def __post_init__(self):
        check_positive('mass_kg', self.mass_kg)
        check_positive('stiffness_n_m', self.stiffness_n_m, allow_zero=True)
        check_positive('damping_n_s_m', self.damping_n_s_m, allow_zero=True)
        check_vector('wall_point_m', self.wall_point_m, 3)
        normal = check_vector('wall_normal', self.wall_normal, 3)
        if not np.linalg.norm(normal) > 0.0:
            raise ValueError('wall_normal: must not be zero')
        check_positive('wall_stiffness_n_m', self.wall_stiffness_n_m, allow_zero=True)
        check_positive('wall_damping_n_s_m', self.wall_damping_n_s_m, allow_zero=True)


class PointFollower:
    """State x [m], v [m/s]; `step(x_ref, v_ref, dt, substeps)` -> wall force [N]."""

    def __init__(self, params: FollowerParams = FollowerParams()):
        self.params = params
        self._n = np.asarray(params.wall_normal, dtype=float)
        self._n /= np.linalg.norm(self._n)
        self._p = np.asarray(params.wall_point_m, dtype=float)
        self._n_list, self._p_list = self._n.tolist(), self._p.tolist()
        self.x = np.zeros(3)
        self.v = np.zeros(3)
        self.f_wall = np.zeros(3)

    def reset(self, x0) -> None:
        """At rest at x0."""
        self.x[:] = x0
        self.v[:] = 0.0
        self.f_wall[:] = 0.0

    def wall_force(self) -> np.ndarray:
        """Force of the wall on the tool at the current state [N] (a new array)."""
        return self._wall_push(self.x.tolist(), self.v.tolist()) * self._n

    def _wall_push(self, x, v) -> float:
        """The wall's force along its normal n [N] at position x, velocity v (3 floats each):
        -(k e + d n.v) with e = n.(x - p) the depth, when inside (e > 0), else 0."""
        (n0, n1, n2), (w0, w1, w2) = self._n_list, self._p_list
        depth = n0 * (x[0] - w0) + n1 * (x[1] - w1) + n2 * (x[2] - w2)
        if depth <= 0.0:
            return 0.0
        p = self.params
        return -(p.wall_stiffness_n_m * depth
                 + p.wall_damping_n_s_m * (n0 * v[0] + n1 * v[1] + n2 * v[2]))

    def step(self, x_ref, v_ref, dt: float, substeps: int = 10) -> np.ndarray:
        """Advance dt; returns the wall force at the end (this object's buffer).

        The substeps run on Python floats, one component at a time: on 3-vectors each numpy
        operation costs more than the arithmetic, and remote_sim takes a step every cycle."""
        p = self.params
        h, inv_m = dt / substeps, 1.0 / p.mass_kg
        k, d = p.stiffness_n_m, p.damping_n_s_m
        n0, n1, n2 = self._n_list
        r0, r1, r2 = (float(c) for c in x_ref)
        s0, s1, s2 = (float(c) for c in v_ref)
        x0, x1, x2 = self.x.tolist()
        v0, v1, v2 = self.v.tolist()
        for _ in range(substeps):
            push = self._wall_push((x0, x1, x2), (v0, v1, v2))
            f0 = k * (r0 - x0) + d * (s0 - v0) + push * n0
            f1 = k * (r1 - x1) + d * (s1 - v1) + push * n1
            f2 = k * (r2 - x2) + d * (s2 - v2) + push * n2
            x0, x1, x2 = x0 + h * v0, x1 + h * v1, x2 + h * v2
            v0, v1, v2 = v0 + h * f0 * inv_m, v1 + h * f1 * inv_m, v2 + h * f2 * inv_m
        self.x[:] = (x0, x1, x2)
        self.v[:] = (v0, v1, v2)
        self.f_wall[:] = self.wall_force()
        return self.f_wall
