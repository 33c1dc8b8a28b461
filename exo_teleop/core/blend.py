"""Bumpless transfer between torque sources (controller modes, reference lost or regained).

At a switch the offset between the old output and the new source's first output is kept
and decays linearly to zero over `blend_s`: out = tau_new + (1 - t / blend_s) offset. So the
command changes by at most |offset| dt / blend_s per step on top of the sources' own motion.
"""

import numpy as np

from .tables import N_JOINTS, check_positive


class TorqueBlend:
    """Keeps a torque command continuous across a change of its source [N m]."""

    def __init__(self, blend_s: float):
        check_positive('blend_s', blend_s, allow_zero=True)
        self.blend_s = float(blend_s)
        self.out = np.zeros(N_JOINTS)
        self._offset = np.zeros(N_JOINTS)
        self._remaining_s = 0.0
        self._pending = False

    def reset(self) -> None:
        """No transfer in progress, last output zero."""
        self.out[:] = 0.0
        self._offset[:] = 0.0
        self._remaining_s = 0.0
        self._pending = False

    def switch(self) -> None:
        """The source changes before the next step: blend from the last output."""
        self._pending = True

    @property
    def blending(self) -> bool:
        """True while an offset is still decaying."""
        return self._pending or self._remaining_s > 0.0

    def step(self, tau_source: np.ndarray, dt: float) -> np.ndarray:
        """Output for this step (this object's buffer) given the current source's torque."""
        if self._pending:
            self._offset[:] = self.out - tau_source
            self._remaining_s = self.blend_s
            self._pending = False
        elif self._remaining_s > 0.0:
            self._remaining_s = max(0.0, self._remaining_s - dt)
        if self._remaining_s > 0.0:
            weight = self._remaining_s / self.blend_s
            np.multiply(self._offset, weight, out=self.out)
            self.out += tau_source
        else:
            self.out[:] = tau_source
        return self.out
