"""mock_hardware: arm scenarios and parameter validation."""

import numpy as np
import pytest
from rclpy.parameter import Parameter

from exo_teleop.core.human import HumanArmParams, random_smooth_motion
from exo_teleop.core.tables import default_limits
from exo_teleop.nodes.common import ParameterError
from exo_teleop.nodes.mock_hardware import MockHardware


def test_random_smooth_motion_is_seeded_bounded_and_starts_at_rest():
    params = HumanArmParams()
    t = np.arange(0.0, 60.0, 0.001)
    a = random_smooth_motion(params, seed=3)(t)
    b = random_smooth_motion(params, seed=3)(t)
    np.testing.assert_array_equal(a, b)
    centre, amplitude = np.array(params.centre_rad), np.array(params.amplitude_rad)
    assert np.all(np.abs(a - centre) <= amplitude + 1e-12)
    lim = default_limits()
    assert np.all(a >= lim.q_min_rad) and np.all(a <= lim.q_max_rad)
    np.testing.assert_allclose(a[0], centre)
    assert np.abs(np.diff(a[:3], axis=0)).max() < 1e-6  # starts from rest
    assert not np.array_equal(a, random_smooth_motion(params, seed=4)(t))


@pytest.mark.parametrize('scenario', ['idle', 'circle', 'random_smooth', 'sinusoid'])
def test_scenarios_build_and_move_the_arm_as_named(ros, scenario):
    node = MockHardware(parameter_overrides=[
        Parameter('can_interface', value='virtual'), Parameter('can_channel', value=scenario),
        Parameter('sensors', value=['elbow']), Parameter('elbow.port', value=0),
        Parameter('scenario', value=scenario)])
    try:
        q = node.arm.joint_positions(np.array([0.0, 2.0, 3.0]))
        moved = np.abs(q[1:] - q[0]).max()
        assert (moved == 0.0) if scenario == 'idle' else (moved > 0.01)
    finally:
        node.close()
        node.destroy_node()


@pytest.mark.parametrize('name,value', [('scenario', 'dance'), ('can_interface', 'socketcan'),
                                        ('motor_ids', [1, 1, 2, 3]), ('sensors', ['knee'])])
def test_bad_parameters_refused(ros, name, value):
    with pytest.raises(ParameterError, match=name):
        MockHardware(parameter_overrides=[Parameter(name, value=value),
                                          Parameter('socketcand_port', value=0)])
