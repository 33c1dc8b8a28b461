"""Emulated MIT-mode motor firmware: answers every command and special frame like an AK motor.

Motor-side state comes from the plant (joint side) through the same direction / ratio / offset
as the driver uses: p = d n (q - q0), v = d n q', and the reported position wraps at +-p_max.
In motor mode the motor applies kp (p_des - p) + kd (v_des - v) + t_ff (clipped to t_max);
outside motor mode it applies nothing but still answers (so states can be read before enable).
CAN timeout (`can_timeout_s`, as real firmware can be configured; 0 = off, a "deaf" motor that
keeps its last command forever): no command frame for that long -> no torque until the next.
"""

import collections
import threading
import time

import numpy as np

from ..devices import mit
from ..devices.errors import MalformedFrameError
from ..devices.motors import MotorConfig

REPLY_ARBITRATION_ID = 0x000  # AK firmware answers to the master id


class EmulatedMotor:
    """One motor's firmware state."""

    def __init__(self, cfg: MotorConfig, clock=time.monotonic, can_timeout_s: float = 0.0):
        self.cfg = cfg
        self.clock = clock  # [s]: the mock's plant time (lockstep: simulated)
        self.can_timeout_s = can_timeout_s
        self.last_command_s = -float('inf')
        self.enabled = False
        self.command = mit.MitCommand(0.0, 0.0, 0.0, 0.0, 0.0)
        self.p_rad = 0.0  # motor side, multi-turn, before the firmware zero
        self.v_rad_s = 0.0
        self.zero_rad = 0.0  # set by the zero frame
        self.temperature_c = 30
        self.error = 0  # injected fault code
        self.silent = False  # injected fault: answers nothing
        self.received = collections.deque(maxlen=5000)  # (monotonic s, t_ff) for tests

    def set_joint_state(self, q_rad: float, qd_rad_s: float) -> None:
        """Feed the plant's joint state in."""
        cfg = self.cfg
        self.p_rad = cfg.direction * cfg.transmission_ratio * (q_rad - cfg.zero_offset_rad)
        self.v_rad_s = cfg.direction * cfg.transmission_ratio * qd_rad_s

    def motor_torque(self) -> float:
        """Motor-side torque [N m] applied now."""
        if not self.enabled or self.error or self.timed_out():
            return 0.0
        c, t_max = self.command, self.cfg.ranges.t_max
        t = c.kp * (c.p - self._reported_p()) + c.kd * (c.v - self.v_rad_s) + c.t_ff
        return min(max(t, -t_max), t_max)

    def timed_out(self) -> bool:
        """The firmware's CAN timeout has expired (no command frame for can_timeout_s)."""
        return self.can_timeout_s > 0.0 and \
            self.clock() - self.last_command_s > self.can_timeout_s

    def joint_torque(self) -> float:
        """The applied torque seen at the joint [N m]."""
        return self.cfg.direction * self.cfg.transmission_ratio * self.motor_torque()

    def _reported_p(self) -> float:
        p_max = self.cfg.ranges.p_max
        return (self.p_rad - self.zero_rad + p_max) % (2.0 * p_max) - p_max

    def handle(self, data: bytes) -> bytes | None:
        """Process one received frame; returns the reply (None: no answer)."""
        if self.silent:
            return None
        if len(data) != 8:
            return None  # firmware ignores wrong-DLC frames
        special = mit.SPECIAL_FRAMES.get(bytes(data))
        if special == 'enter':
            self.enabled = True
        elif special == 'exit':
            self.enabled = False
            self.command = mit.MitCommand(0.0, 0.0, 0.0, 0.0, 0.0)
        elif special == 'zero':
            self.zero_rad = self.p_rad
        else:
            try:
                self.command = mit.decode_command(data, self.cfg.ranges)
            except MalformedFrameError:
                return None
            self.last_command_s = self.clock()
            self.received.append((time.monotonic(), self.command.t_ff))
        return mit.encode_reply(self.cfg.motor_id, self._reported_p(), self.v_rad_s,
                                self.motor_torque(), self.temperature_c, self.error,
                                self.cfg.ranges)


class MotorBank:
    """All emulated motors of one bus, thread-safe (CAN threads vs the plant tick)."""

    def __init__(self, configs: list[MotorConfig], clock=time.monotonic,
                 can_timeout_s: float = 0.0):
        self.motors = {c.motor_id: EmulatedMotor(c, clock, can_timeout_s) for c in configs}
        self.lock = threading.Lock()
        self.frames_handled = 0
        self.frames_ignored = 0

    def handle_frame(self, arbitration_id: int, data: bytes) -> list[tuple[int, bytes]]:
        """Replies [(arbitration id, data)] to one frame addressed to `arbitration_id`."""
        motor = self.motors.get(arbitration_id)
        with self.lock:
            reply = motor.handle(data) if motor is not None else None
            if reply is None:
                self.frames_ignored += 1
                return []
            self.frames_handled += 1
        return [(REPLY_ARBITRATION_ID, reply)]

    def joint_torques(self, joint_order: list[int]) -> list[float]:
        """Applied joint torques [N m] for motor ids in chain order."""
        with self.lock:
            return [self.motors[m].joint_torque() for m in joint_order]

    def set_joint_states(self, joint_order: list[int], q, qd) -> None:
        """Feed the plant's joint states in (chain order)."""
        q, qd = np.asarray(q, dtype=float).tolist(), np.asarray(qd, dtype=float).tolist()
        with self.lock:  # in floats, not numpy scalars: 11 -> 7 us a call here
            for motor_id, qi, vi in zip(joint_order, q, qd, strict=True):
                self.motors[motor_id].set_joint_state(qi, vi)
