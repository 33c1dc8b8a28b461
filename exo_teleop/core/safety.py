"""Limits the motor driver enforces on every command, whatever arrives (paper: 20 N m, 1 rad/s).

Per joint, in order: clip to +-torque_limit; above the speed limit, drop any torque that would
accelerate further and add damping on the excess speed; at a joint limit, drop torque that
pushes further out (and damp outward motion); clip again.
"""

import math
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


class MotorImpedance:
    """Joint stiffness and damping run in the motor firmware (MIT mode), bounded and ramped.

    The motor adds kp (q_des - q) + kd (v_des - v) to the feed-forward torque at its own rate,
    free of the host's transport delay. Per cycle, for the measured (q, v):
    - q_des is clipped to the joint limits and v_des to the speed limit;
    - kp and kd are scaled down together where |tau + kp e + kd e'| would exceed the torque
      limit;
    - the gains fade in (out) over ramp_s when a tracked reference appears (disappears), so
      losing the reference is no torque step; fade-out keeps the last q_des, v_des.
    """

    def __init__(self, stiffness_nm_rad, damping_nm_s_rad, limits: JointLimits,
                 ramp_s: float = 0.2):
        check_positive('ramp_s', ramp_s, allow_zero=True)
        self.kp = [float(x) for x in stiffness_nm_rad]
        self.kd = [float(x) for x in damping_nm_s_rad]
        self.limits = limits
        self.ramp_s = ramp_s
        self.scale = 0.0  # 0..1, the fade
        self.q_des = None
        self.v_des = None
        self._q_min = [float(x) for x in limits.q_min_rad]
        self._q_max = [float(x) for x in limits.q_max_rad]

    @property
    def configured(self) -> bool:
        """True if any gain is non-zero."""
        return any(self.kp) or any(self.kd)

    def reset(self) -> None:
        """Gains off at once (faults, disable)."""
        self.scale = 0.0
        self.q_des = self.v_des = None

    def step(self, q_des, v_des, q, qd, tau, dt: float):
        """(kp, kd, q_des, v_des) per joint for this cycle; q_des None = no reference."""
        if q_des is not None:
            self.q_des, self.v_des = list(q_des), list(v_des)
        target = 1.0 if q_des is not None else 0.0
        rate = dt / self.ramp_s if self.ramp_s > 0.0 else 1.0
        self.scale = min(self.scale + rate, target) if target > self.scale else \
            max(self.scale - rate, target)
        n = len(q)
        if self.q_des is None or self.scale == 0.0:
            self.q_des = None if self.scale == 0.0 else self.q_des
            return [0.0] * n, [0.0] * n, list(q), [0.0] * n
        lim, v_lim = self.limits.torque_limit_nm, self.limits.velocity_limit_rad_s
        kp_out, kd_out, qd_out, vd_out = [], [], [], []
        for i in range(n):
            qd_i = min(max(self.q_des[i], self._q_min[i]), self._q_max[i])
            vd_i = min(max(self.v_des[i], -v_lim), v_lim)
            kp, kd = self.kp[i] * self.scale, self.kd[i] * self.scale
            pd = kp * (qd_i - q[i]) + kd * (vd_i - qd[i])
            total = tau[i] + pd
            if abs(total) > lim and pd != 0.0:
                factor = max(0.0, min(1.0, (math.copysign(lim, total) - tau[i]) / pd))
                kp, kd = kp * factor, kd * factor
            kp_out.append(kp)
            kd_out.append(kd)
            qd_out.append(qd_i)
            vd_out.append(vd_i)
        return kp_out, kd_out, qd_out, vd_out


def command_fresh(now_s: float, arrival_s: float, stamp_s: float, timeout_s: float) -> bool:
    """Whether a command may still be applied at now_s: it arrived at most timeout_s ago and
    the joint state it answers (stamp_s, the same clock; 0 = unstamped, judged by arrival
    alone) is at most timeout_s old. A controller that dies thus stops moving the arm within
    timeout_s of the last state it saw, however late its last commands are delivered."""
    if now_s - arrival_s > timeout_s:
        return False
    return stamp_s <= 0.0 or now_s - stamp_s <= timeout_s


# event-driven judges (a node that checks an input at each joint state) credit at most this
# fraction of the input's timeout per check: a stall of their host alone never trips them
ON_SCHEDULE_FRACTION = 0.25


def on_schedule_step_s(period_s: float, timeout_s: float, periods: float) -> float:
    """The most one check of a judge running every period_s credits to a timeout_s rule:
    max(`periods` periods, ON_SCHEDULE_FRACTION of the timeout)."""
    if not (period_s > 0 and timeout_s > 0):
        raise ValueError(f'period_s and timeout_s must be > 0, got {period_s}, {timeout_s}')
    return max(periods * period_s, ON_SCHEDULE_FRACTION * timeout_s)


class OnScheduleAge:
    """Age [s] of the newest sample of one input, counted only over time in which its judge
    ran on schedule: every event (`heard`, `check`) adds the time since the previous one, but
    at most `max_step_s`. A judge stalled by its host has not lost its input, it has not
    looked: what arrived meanwhile is read before its next check. A truly silent input is
    judged stale within its timeout plus one check, provided checks come less than max_step_s
    apart. Never heard: the age is infinite."""

    def __init__(self, max_step_s: float):
        if not max_step_s > 0:
            raise ValueError(f'max_step_s must be > 0, got {max_step_s}')
        self.max_step_s = max_step_s
        self.reset()

    def reset(self) -> None:
        self.age_s = math.inf
        self._last_s = None

    def _advance(self, now_s: float) -> None:
        if self._last_s is not None:
            self.age_s += min(max(now_s - self._last_s, 0.0), self.max_step_s)
        self._last_s = now_s if self._last_s is None else max(now_s, self._last_s)

    def heard(self, now_s: float) -> None:
        """A valid sample arrived."""
        self._advance(now_s)
        self.age_s = 0.0

    def check(self, now_s: float) -> float:
        """The age now (on-schedule time since the newest sample)."""
        self._advance(now_s)
        return self.age_s

    def fresh(self, now_s: float, timeout_s: float) -> bool:
        return self.check(now_s) <= timeout_s

    @property
    def last_event_s(self) -> float:
        """When the judge last looked (-inf: never)."""
        return -math.inf if self._last_s is None else self._last_s


class SilenceDetector:
    """How long each motor has owed a reply [s], counted only over time in which the caller
    ran on schedule (OnScheduleAge per motor): after a host stall the replies that came
    meanwhile are read before the next check, so a driver that did not look has not lost
    the motor.

    A check credits the time since the previous one, but at most max(`on_schedule_periods`
    periods, ON_SCHEDULE_FRACTION of the timeout), as every other freshness rule: a driver
    that runs late but runs (a 1 kHz loop at 650 Hz) counts its silence in full, so a silent
    motor faults within the timeout plus one cycle of wall time; one stall adds at most a
    quarter of the timeout, so it takes more than four in a row without a reply between them."""

    def __init__(self, n_motors: int, period_s: float, timeout_s: float,
                 on_schedule_periods: float = 1.5):
        self.timeout_s = timeout_s
        self.max_step_s = on_schedule_step_s(period_s, timeout_s, on_schedule_periods)
        self.ages = [OnScheduleAge(self.max_step_s) for _ in range(n_motors)]
        self.reset()

    def reset(self) -> None:
        for age in self.ages:
            age.reset()
            age.age_s = 0.0  # owed from the first update on

    @property
    def silent_s(self) -> list[float]:
        return [a.age_s for a in self.ages]

    def update(self, now_s: float, owing: list[bool]) -> list[int]:
        """Account the time since the last call; returns the motors silent too long."""
        for age, owes in zip(self.ages, owing, strict=True):
            if owes:
                age.check(now_s)
            else:
                age.heard(now_s)
        return [i for i, s in enumerate(self.silent_s) if s > self.timeout_s]


class ReplyAges:
    """Age [s] of each motor's newest reply, counted over the caller's on-schedule time
    (OnScheduleAge per motor): what ~/enable and the 'not answering' diagnostic judge. A
    driver stalled by its host finds the replies that came meanwhile at its next poll, so
    the stall adds at most one step (max(`on_schedule_periods` periods, ON_SCHEDULE_FRACTION
    of `timeout_s`)); a motor that stays silent while the driver runs ages in full."""

    def __init__(self, n_motors: int, period_s: float, timeout_s: float,
                 on_schedule_periods: float = 1.5):
        self.timeout_s = timeout_s
        step_s = on_schedule_step_s(period_s, timeout_s, on_schedule_periods)
        self.ages = [OnScheduleAge(step_s) for _ in range(n_motors)]
        self._stamps_s = [None] * n_motors

    def note(self, now_s: float, reply_stamps_s: list[float]) -> None:
        """After a poll: each motor whose newest reply stamp changed is heard, the rest age."""
        for i, (age, stamp) in enumerate(zip(self.ages, reply_stamps_s, strict=True)):
            if stamp and stamp != self._stamps_s[i]:
                self._stamps_s[i] = stamp
                age.heard(now_s)
            else:
                age.check(now_s)

    def age_s(self, i: int, now_s: float) -> float:
        """Motor i's reply age now [s] (inf: never heard)."""
        return self.ages[i].check(now_s)

    def stale(self, now_s: float) -> list[int]:
        """The motors whose reply age exceeds timeout_s now."""
        return [i for i in range(len(self.ages)) if self.age_s(i, now_s) > self.timeout_s]
