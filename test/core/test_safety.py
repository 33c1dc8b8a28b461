"""TorqueSafety: the driver's always-on limits, hand-computed."""

import pytest

from exo_teleop.core.safety import SafetyParams, TorqueSafety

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
