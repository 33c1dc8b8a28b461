"""What the bus does to the loop, for the offline simulation (`exo-teleop sim --wire`).

On the node graph (and in lockstep, which reproduces it exactly) a motor answers a command at
once with its state, and the driver reads that answer at the next cycle: the torque computed
from the state of cycle k reaches the joint one cycle later. The MIT fields quantize what
crosses: position 16 bits over +-p_max, velocity and torque 12 bits over +-v_max / +-t_max
(the AK10-9's 12.5 rad, 50 rad/s, 65 N m by default: 0.38 mrad, 0.024 rad/s, 0.032 N m).
The RDT counts (1e6 per N) are far below both and are left out.
"""

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WireParams:
    """enabled: model the wire; delay_steps: cycles from a state to its torque at the joint."""

    enabled: bool = False
    delay_steps: int = 1
    quantize: bool = True
    p_max_rad: float = 12.5
    v_max_rad_s: float = 50.0
    t_max_nm: float = 65.0
    p_bits: int = 16
    v_bits: int = 12
    t_bits: int = 12

    def __post_init__(self):
        if self.delay_steps < 0:
            raise ValueError(f'wire.delay_steps: must be >= 0, got {self.delay_steps}')


def quantize(x: np.ndarray, x_max: float, bits: int, unbiased: bool) -> np.ndarray:
    """x through an unsigned `bits`-bit MIT field over [-x_max, x_max]: clipped, truncated
    (the encoder), back to the bin's start (the firmware decoding a command) or its middle
    (`unbiased`: the driver decoding a reply, devices/mit.decode_reply)."""
    levels = (1 << bits) - 1
    span = 2.0 * x_max
    u = np.floor((np.clip(x, -x_max, x_max) + x_max) * levels / span)
    return (u + (0.5 if unbiased else 0.0)) * span / levels - x_max


class Wire:
    """The measured state and the delayed, quantized torque of one simulated loop."""

    def __init__(self, params: WireParams, n_joints: int):
        self.p = params
        self.n = n_joints
        self.reset()

    def reset(self) -> None:
        self._queue = deque([np.zeros(self.n)] * self.p.delay_steps)

    def measure(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, q') as the driver reads them from a reply [rad, rad/s]."""
        if not self.p.quantize:
            return q.copy(), qd.copy()
        return (quantize(q, self.p.p_max_rad, self.p.p_bits, unbiased=True),
                quantize(qd, self.p.v_max_rad_s, self.p.v_bits, unbiased=True))

    def send(self, tau_nm: np.ndarray) -> np.ndarray:
        """Queue the torque just computed; returns the one the joint gets now [N m]."""
        if self.p.quantize:
            tau_nm = quantize(tau_nm, self.p.t_max_nm, self.p.t_bits, unbiased=False)
        self._queue.append(np.array(tau_nm, dtype=float))
        return self._queue.popleft()
