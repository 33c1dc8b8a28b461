"""A 1-DoF delayed bilateral teleoperation against a stiff wall (position-force architecture).

Leader: mass m_l, damping b_l, held by the human through a spring-damper that pulls it
towards `push_to_m` (past the wall) until `release_s`. Forward channel: the leader's
velocity (the follower integrates its position command from it). Follower: mass m_f under a
PD towards the command; unilateral wall k_e (x > wall_m). Backward channel: the measured
contact force, displayed on the leader. Each way `delay_s`. Control at dt_control_s, physics
(explicit Euler) at dt_physics_s. With `passivity` on, core/passivity.py's leader and
follower controllers keep the channel passive. It is the classic 1-DoF delayed-contact set-up of
the time-domain passivity literature (Ryu and Hannaford).
"""

from collections import deque
from dataclasses import dataclass

import numpy as np

from .passivity import FollowerPassivity, LeaderPassivity, PassivityParams


@dataclass(frozen=True)
class WallCase:
    """Parameters of the 1-DoF case (SI units)."""

    m_l: float = 1.0
    b_l: float = 0.5
    k_h: float = 200.0
    b_h: float = 5.0
    push_to_m: float = 0.08
    release_s: float = 3.0
    m_f: float = 2.0
    kp_f: float = 1000.0
    kd_f: float = 20.0
    wall_m: float = 0.05
    k_e: float = 2000.0
    delay_s: float = 0.025  # one way
    dt_control_s: float = 0.001
    dt_physics_s: float = 0.0001
    duration_s: float = 6.0


def run_wall_case(case: WallCase, passivity: bool | str,
                  params: PassivityParams | None = None) -> dict:
    """Simulate; returns time series (t, x_l, x_f, f_display, e_channel, alpha, beta).

    passivity: False, True / 'two_port' (both sides, energies exchanged) or 'one_port' (the
    leader alone observes its own port: what a bridge can do with any remote robot).
    """
    one_port = passivity == 'one_port'
    params = params or PassivityParams()
    n = int(round(case.duration_s / case.dt_control_s))
    sub = int(round(case.dt_control_s / case.dt_physics_s))
    d = max(1, int(round(case.delay_s / case.dt_control_s)))
    dt = case.dt_control_s
    fwd = deque([(0.0, 0.0)] * d)  # (v_l, E_in_L) in flight to the follower
    bwd = deque([(0.0, 0.0)] * d)  # (F_e, E_in_R) in flight to the leader
    leader, follower = LeaderPassivity(params), FollowerPassivity(params)
    x_l = v_l = x_f = v_f = x_sd = 0.0
    f_e = 0.0
    e_channel = 0.0
    out = {k: np.zeros(n) for k in ('t', 'x_l', 'x_f', 'f_display', 'e_channel', 'alpha',
                                    'beta')}
    for k in range(n):
        t = k * dt
        # follower side: receive the leader's velocity, command, send the force back
        v_recv, e_in_l = fwd.popleft()
        v_sd = v_recv
        if passivity and not one_port:
            v_sd = float(follower.step([v_recv], [f_e], e_in_l, dt)[0])
        else:
            follower.energy.add(-f_e * v_sd, dt)
        x_sd += dt * v_sd
        bwd.append((f_e, follower.energy.e_in))
        # leader side: receive the force, display it
        f_recv, e_in_r = bwd.popleft()
        f_display = f_recv
        if passivity:
            f_display = float(leader.step([f_recv], [v_l], None if one_port else e_in_r,
                                          dt)[0])
        else:
            leader.energy.add(f_recv * v_l, dt)
        fwd.append((v_l, leader.energy.e_in))
        e_channel += dt * (f_display * v_l - v_sd * f_e)
        # physics until the next control sample
        for _ in range(sub):
            h = case.dt_physics_s
            f_h = (case.k_h * (case.push_to_m - x_l) - case.b_h * v_l) if t < case.release_s \
                else 0.0
            a_l = (f_h - case.b_l * v_l - f_display) / case.m_l
            f_e = case.k_e * max(x_f - case.wall_m, 0.0)
            f_pd = case.kp_f * (x_sd - x_f) + case.kd_f * (v_sd - v_f)
            a_f = (f_pd - f_e) / case.m_f
            x_l, v_l = x_l + h * v_l, v_l + h * a_l
            x_f, v_f = x_f + h * v_f, v_f + h * a_f
        for key, value in (('t', t), ('x_l', x_l), ('x_f', x_f), ('f_display', f_display),
                           ('e_channel', e_channel), ('alpha', leader.alpha),
                           ('beta', follower.beta)):
            out[key][k] = value
    return out
