"""Limits the motor driver enforces on every command, whatever arrives (paper: 20 N m, 1 rad/s).

Per joint, in order: clip to +-torque_limit; above the speed limit, drop any torque that would
accelerate further and add damping on the excess speed; at a joint limit, drop torque that
pushes further out (and damp outward motion); clip again.
"""

from dataclasses import dataclass, field

from .tables import JointLimits, check_positive, default_limits


@dataclass(frozen=True)
class SafetyParams:
    """Torque/speed/position limits and the damping used beyond them."""

    limits: JointLimits = field(default_factory=default_limits)
    overspeed_damping_nm_s_rad: float = 10.0  # on |q'| - v_max, and on outward speed at a limit

    def __post_init__(self):
        check_positive('overspeed_damping_nm_s_rad', self.overspeed_damping_nm_s_rad,
                       allow_zero=True)


class TorqueSafety:
    """`apply(q, qd, tau) -> safe tau` (lists or arrays of 4 floats in, list out)."""

    def __init__(self, params: SafetyParams = SafetyParams()):
        self.params = params
        lim = params.limits
        self._tau_max = lim.torque_limit_nm
        self._v_max = lim.velocity_limit_rad_s
        self._q_min = [float(x) for x in lim.q_min_rad]
        self._q_max = [float(x) for x in lim.q_max_rad]
        self._damping = params.overspeed_damping_nm_s_rad

    def apply(self, q, qd, tau) -> list[float]:
        """Safe joint torques [N m] for measured q [rad], qd [rad/s] and requested tau."""
        out = []
        t_max, v_max, damping = self._tau_max, self._v_max, self._damping
        for i, (qi, vi, ti) in enumerate(zip(q, qd, tau, strict=True)):
            t = min(max(float(ti), -t_max), t_max)
            if abs(vi) > v_max:
                if t * vi > 0.0:
                    t = 0.0
                t -= damping * (vi - v_max if vi > 0.0 else vi + v_max)
            if qi >= self._q_max[i]:
                t = min(t, 0.0) - damping * max(vi, 0.0)
            elif qi <= self._q_min[i]:
                t = max(t, 0.0) - damping * min(vi, 0.0)
            out.append(min(max(t, -t_max), t_max))
        return out
