"""TorqueSafety: the driver's always-on limits, hand-computed."""

import numpy as np
import pytest

from exo_teleop.core.safety import SafetyParams, TorqueSafety, command_fresh

HOME = [0.0, 0.3, 0.0, 0.6]


def test_torque_clipped_to_the_limit():
    safety = TorqueSafety()
    assert safety.apply(HOME, [0.0] * 4, [50.0, -50.0, 5.0, -20.0]) == [20.0, -20.0, 5.0, -20.0]


def test_overspeed_drops_accelerating_torque_and_damps_the_excess():
    """q' = 1.5 rad/s > 1: +5 N m would accelerate -> 0, minus 10 * 0.5 = -5 N m damping;
    a braking -3 N m is kept and damped too: -3 - 5 = -8; -1.2 rad/s with +4 N m: 4 + 2."""
    safety = TorqueSafety(SafetyParams(overspeed_damping_nm_s_rad=10.0))
    out = safety.apply(HOME, [1.5, 1.5, -1.2, 0.5], [5.0, -3.0, 4.0, 5.0])
    assert out == pytest.approx([-5.0, -8.0, 6.0, 5.0])


def test_joint_limits_drop_torque_pushing_outwards():
    safety = TorqueSafety()
    q = [1.6, -0.6, 0.0, 2.3]  # beyond q_max[0], q_min[1], q_max[3]
    out = safety.apply(q, [0.0, 0.0, 0.0, 0.2], [3.0, -3.0, 3.0, 2.0])
    assert out == pytest.approx([0.0, 0.0, 3.0, -2.0])  # joint 4: 0 - 10 * 0.2
    assert safety.apply(q, [0.0] * 4, [-3.0, 3.0, 0.0, -1.0]) == [-3.0, 3.0, 0.0, -1.0]


def test_bad_damping_is_refused():
    with pytest.raises(ValueError, match='overspeed_damping_nm_s_rad'):
        SafetyParams(overspeed_damping_nm_s_rad=-1.0)


def test_motor_impedance_fades_in_and_out_and_respects_the_torque_limit():
    from exo_teleop.core.safety import MotorImpedance
    from exo_teleop.core.tables import default_limits
    lim = default_limits()
    imp = MotorImpedance([50.0] * 4, [5.0] * 4, lim, ramp_s=0.1)
    q, qd, tau = [0.0, 0.5, 0.0, 1.0], [0.0] * 4, [1.0, 0.0, 0.0, 0.0]
    q_des, v_des = [0.01, 0.5, 0.0, 1.0], [0.0] * 4
    kp, kd, _, _ = imp.step(q_des, v_des, q, qd, tau, 0.01)
    assert kp[0] == pytest.approx(5.0) and kd[0] == pytest.approx(0.5)  # 1/10 of the fade
    for _ in range(20):
        kp, kd, qd_out, _ = imp.step(q_des, v_des, q, qd, tau, 0.01)
    assert kp == [50.0] * 4 and kd == [5.0] * 4
    # far from the target: gains scaled so tau + kp e = the 20 N m limit exactly
    kp, kd, _, _ = imp.step([1.0, 0.5, 0.0, 1.0], v_des, q, qd, tau, 0.01)
    assert tau[0] + kp[0] * 1.0 == pytest.approx(lim.torque_limit_nm)
    # a target beyond the joint limit is clipped to it; a speed beyond the limit too
    _, _, qd_out, vd_out = imp.step([9.0, 0.5, 0.0, 1.0], [5.0, 0, 0, 0], q, qd, tau, 0.01)
    assert qd_out[0] == pytest.approx(lim.q_max_rad[0])
    assert vd_out[0] == pytest.approx(lim.velocity_limit_rad_s)
    # reference gone: the gains fade out over ramp_s, holding the last target
    scales = [imp.step(None, None, q, qd, tau, 0.01)[0][1] / 50.0 for _ in range(12)]
    assert np.allclose(np.diff(scales[:10]), -0.1)
    assert scales[-1] == 0.0 and imp.q_des is None


def test_silence_counts_only_on_schedule_time():
    """1 kHz, 20 ms timeout: a check credits at most 5 ms (a quarter of the timeout). A 100 ms
    stall of the caller while a reply is owed adds only 5 ms; a motor that stays silent while
    the caller runs on schedule trips after 20 ms plus at most one cycle; a reply resets it."""
    from exo_teleop.core.safety import SilenceDetector
    det = SilenceDetector(2, period_s=0.001, timeout_s=0.02)
    t = 0.0
    assert det.update(t, [False, False]) == []
    t += 0.1  # host stall: the caller did not look for 100 ms
    assert det.update(t, [True, True]) == []
    assert det.silent_s == pytest.approx([0.005, 0.005])
    t += 0.001
    assert det.update(t, [False, True]) == []  # motor 0's reply came meanwhile
    assert det.silent_s == pytest.approx([0.0, 0.006])
    tripped_at = None
    for k in range(1, 40):  # motor 1 stays silent, the caller on schedule
        t += 0.001
        if det.update(t, [False, True]) and tripped_at is None:
            tripped_at = k
            silent_at_trip_s = det.silent_s[1]
    # 6 ms already owed, then 1 ms per cycle: over 20 ms at the 15th cycle (within float
    # rounding of 20 ms at the 14th)
    assert tripped_at in (14, 15), tripped_at
    assert 0.02 <= silent_at_trip_s <= 0.021
    assert det.silent_s[0] == 0.0


def test_silence_of_a_late_but_running_caller_counts_in_full():
    """A 1 kHz driver that only manages 625 Hz (a cycle every 1.6 ms, under the 5 ms cap)
    counts each cycle in full: a motor silent from t = 0 faults at the first cycle after
    20 ms of wall time (the 13th, at 20.8 ms), not after 20 ms of 1.5-period credits
    (14 cycles of 1.5 ms = 22.4 ms wall)."""
    from exo_teleop.core.safety import SilenceDetector
    det = SilenceDetector(1, period_s=0.001, timeout_s=0.02)
    det.update(0.0, [True])
    cycle = next(k for k in range(1, 100) if det.update(k * 0.0016, [True]))
    assert cycle == 13  # 12 x 1.6 = 19.2 ms <= 20 < 13 x 1.6 = 20.8 ms
    assert det.silent_s[0] == pytest.approx(0.0208)


def test_more_than_four_stalls_in_a_row_are_needed_to_trip_it():
    """Stalls of 100 ms with no reply in between add 5 ms each: four leave it at 20 ms, not
    over the timeout; the fifth puts it at 25 ms."""
    from exo_teleop.core.safety import SilenceDetector
    det = SilenceDetector(1, period_s=0.001, timeout_s=0.02)
    det.update(0.0, [True])
    faults = [bool(det.update(0.1 * k, [True])) for k in range(1, 6)]
    assert faults == [False, False, False, False, True]


def test_silence_detector_refuses_bad_periods():
    from exo_teleop.core.safety import SilenceDetector
    with pytest.raises(ValueError, match='timeout_s'):
        SilenceDetector(4, period_s=0.001, timeout_s=0.0)


def test_reply_ages_forgive_a_stalled_driver_but_not_a_silent_motor():
    """1 kHz, 100 ms (what ~/enable wants): a step credits at most 25 ms. Replies stamped at
    each poll keep both motors at age 0; a 300 ms stall of the driver (its next poll finds
    the replies that came meanwhile) never makes a motor stale; a motor whose stamp stops
    changing while the driver polls on schedule is stale after 100 ms plus a cycle."""
    from exo_teleop.core.safety import ReplyAges
    ages = ReplyAges(2, period_s=0.001, timeout_s=0.1)
    assert ages.stale(0.0) == [0, 1]  # never heard
    t = 0.0
    for _ in range(10):
        t += 0.001
        ages.note(t, [t, t])
    assert ages.stale(t) == [] and ages.age_s(0, t) == 0.0
    # the driver stalls 300 ms; a service asks meanwhile: 25 ms credited, not 300
    assert ages.age_s(0, t + 0.3) == pytest.approx(0.025)
    t += 0.3
    ages.note(t, [t - 0.0005, t - 0.0005])  # the poll after the stall finds fresh replies
    assert ages.stale(t) == [] and ages.age_s(1, t) == 0.0
    last_reply_s = t  # motor 1 goes silent from here on, the driver runs on schedule
    stale_at = None
    for k in range(1, 200):
        t += 0.001
        ages.note(t, [t, last_reply_s])
        if ages.stale(t) and stale_at is None:
            stale_at = k
    assert stale_at in (100, 101), stale_at  # over 100 ms at the 101st cycle (rounding)
    assert ages.stale(t) == [1]


def test_reply_ages_refuse_bad_periods():
    from exo_teleop.core.safety import ReplyAges
    with pytest.raises(ValueError, match='timeout_s'):
        ReplyAges(4, period_s=0.001, timeout_s=0.0)


def test_a_command_is_fresh_only_while_its_arrival_and_its_state_are_recent():
    timeout_s = 0.1
    # arrived 0.02 s ago, answering a state 0.05 s old: applied
    assert command_fresh(10.0, 9.98, 9.95, timeout_s)
    # arrived 0.02 s ago but answering a state 0.12 s old (delivered late): zero torque,
    # where an arrival-only watchdog would apply it until 10.08
    assert not command_fresh(10.0, 9.98, 9.88, timeout_s)
    # answering a fresh state but arrived 0.15 s ago (nothing since): zero torque
    assert not command_fresh(10.0, 9.85, 9.99, timeout_s)
    # unstamped (by hand): arrival alone
    assert command_fresh(10.0, 9.95, 0.0, timeout_s)
    assert not command_fresh(10.0, 9.85, 0.0, timeout_s)
