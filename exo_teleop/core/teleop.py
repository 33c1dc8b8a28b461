"""Leader-side teleoperation maps: joints, workspace with clutch, link-loss fade, feedback.

- JointMap: remote joint = sign * scale * q + offset, per joint, renamed.
- WorkspaceMap: p_out = p_out_anchor + scale (p - p_in_anchor); engaging the clutch sets the
  anchors (p_in = the hand now, p_out = the last output), so the operator can re-index
  without the remote jumping. While disengaged the output holds.
- LinkFade: a gain in [0, 1] that falls to 0 within down_s when the follower data goes
  stale and climbs back over up_s when it returns.
- feedback_torque: tau = J_hand^T [f; m], scaled as a whole so no joint exceeds the limit
  (the direction of the felt wrench is kept).
"""

from dataclasses import dataclass

import numpy as np

from .tables import N_JOINTS, check_positive, check_vector


@dataclass(frozen=True)
class JointMap:
    """Per-joint mapping to the remote robot's joints."""

    names: tuple = ('shoulder_1', 'shoulder_2', 'shoulder_3', 'elbow')
    sign: tuple = (1.0,) * N_JOINTS
    scale: tuple = (1.0,) * N_JOINTS
    offset_rad: tuple = (0.0,) * N_JOINTS

    def __post_init__(self):
        if len(self.names) != N_JOINTS or len(set(self.names)) != N_JOINTS or not all(
                self.names):
            raise ValueError(f'names: need {N_JOINTS} distinct names, got {list(self.names)}')
        sign = check_vector('sign', self.sign, N_JOINTS)
        if not np.all(np.abs(sign) == 1.0):
            raise ValueError(f'sign: each must be +1 or -1, got {sign.tolist()}')
        check_vector('scale', self.scale, N_JOINTS)
        check_vector('offset_rad', self.offset_rad, N_JOINTS)

    def apply(self, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """(remote positions, remote velocities)."""
        gain = np.asarray(self.sign) * np.asarray(self.scale)
        return gain * np.asarray(q) + np.asarray(self.offset_rad), gain * np.asarray(qd)


class WorkspaceMap:
    """Leader hand position -> remote target position, with scale and clutch."""

    def __init__(self, scale: float):
        check_positive('workspace_scale', scale)
        self.scale = float(scale)
        self.engaged = False
        self._p_in = np.zeros(3)
        self._p_out = None
        self.out = None

    def engage(self, p_hand) -> None:
        """Clutch in: from now on the output follows the hand from where both are."""
        self._p_in = np.array(p_hand, dtype=float)
        self._p_out = self._p_in.copy() if self.out is None else self.out.copy()
        self.engaged = True

    def release(self) -> None:
        """Clutch out: the output holds."""
        self.engaged = False

    def step(self, p_hand) -> np.ndarray:
        """Output for this hand position (held while disengaged)."""
        if self.engaged:
            self.out = self._p_out + self.scale * (np.asarray(p_hand, dtype=float) - self._p_in)
        elif self.out is None:
            self.out = np.array(p_hand, dtype=float)
        return self.out


class LinkFade:
    """Feedback gain that fades out on link loss and back in when data returns."""

    def __init__(self, down_s: float, up_s: float):
        check_positive('down_s', down_s)
        check_positive('up_s', up_s)
        self.down_s, self.up_s = down_s, up_s
        self.gain = 0.0

    def step(self, fresh: bool, dt: float) -> float:
        """Advance dt; returns the gain."""
        if fresh:
            self.gain = min(1.0, self.gain + dt / self.up_s)
        else:
            self.gain = max(0.0, self.gain - dt / self.down_s)
        return self.gain


def feedback_torque(J_hand: np.ndarray, wrench: np.ndarray, limit_nm: float) -> np.ndarray:
    """J_hand^T w [N m] (w = [f, m] on the hand, exo_base axes), scaled down to the limit."""
    tau = J_hand.T @ np.asarray(wrench, dtype=float)
    peak = float(np.abs(tau).max())
    return tau * (limit_nm / peak) if peak > limit_nm else tau


def rpy_matrix(rpy) -> np.ndarray:
    """Rotation matrix of roll, pitch, yaw [rad] (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def quaternion_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternion [x, y, z, w] of a rotation matrix."""
    import pinocchio as pin
    return np.array(pin.Quaternion(np.asarray(R, dtype=float)).coeffs())
