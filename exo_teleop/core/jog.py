"""A jog: a bounded torque on one joint for a bounded time, added to what the controller
commands (commissioning a rig: `exo-teleop ctl jog JOINT --torque T --for S`). Positive
torque drives the joint in its positive direction (docs/model.md); the sum stays within the
controller's torque limit, and the driver's limits apply after it as always."""

import math

import numpy as np

JOG_MAX_S = 2.0  # the longest jog [s]


def jog_refusal(joint: str, torque_nm: float, duration_s: float, limit_nm: float,
                joints) -> str:
    """'' if the jog may run, else why not (naming the bound)."""
    if joint not in joints:
        return f'jog_joint: {joint!r} is not a joint ({", ".join(joints)})'
    if not math.isfinite(torque_nm) or abs(torque_nm) > limit_nm:
        return (f'jog_torque_nm: |{torque_nm:g}| N m is above the torque limit '
                f'torque_limit_nm {limit_nm:g} N m')
    if not 0.0 < duration_s <= JOG_MAX_S:
        return f'jog_for_s: must be in (0, {JOG_MAX_S:g}] s, got {duration_s:g}'
    return ''


class Jog:
    """The jog torque [N m] per joint at a time [s]: T on one joint until it ends, else 0."""

    def __init__(self, n_joints: int):
        self.torque_nm = np.zeros(n_joints)
        self.until_s = -math.inf

    def reset(self) -> None:
        self.torque_nm[:] = 0.0
        self.until_s = -math.inf

    def start(self, joint_index: int, torque_nm: float, duration_s: float,
              now_s: float) -> None:
        self.reset()
        self.torque_nm[joint_index] = torque_nm
        self.until_s = now_s + duration_s

    def active(self, now_s: float) -> bool:
        return now_s < self.until_s

    def torque(self, now_s: float) -> np.ndarray:
        """The jog's torque now: T on its joint while it runs, zeros after."""
        if not self.active(now_s) and self.until_s > -math.inf:
            self.reset()
        return self.torque_nm
