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
        depth = float(self._n @ (self.x - self._p))
        if depth <= 0.0:
            return np.zeros(3)
        p = self.params
        return -(p.wall_stiffness_n_m * depth + p.wall_damping_n_s_m * float(self._n @ self.v)
                 ) * self._n

    def step(self, x_ref, v_ref, dt: float, substeps: int = 10) -> np.ndarray:
        """Advance dt; returns the wall force at the end (this object's buffer)."""
        p = self.params
        h = dt / substeps
        x_ref, v_ref = np.asarray(x_ref, dtype=float), np.asarray(v_ref, dtype=float)
        for _ in range(substeps):
            force = (p.stiffness_n_m * (x_ref - self.x) + p.damping_n_s_m * (v_ref - self.v)
                     + self.wall_force())
            self.x += h * self.v
            self.v += h * force / p.mass_kg
        self.f_wall[:] = self.wall_force()
        return self.f_wall
