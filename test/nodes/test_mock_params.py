"""mock_hardware's miswiring parameters: what a rig built wrong looks like, and the names
they refuse."""

import pytest

from exo_teleop.nodes.common import ParameterError
from exo_teleop.nodes.mock_params import check_miswiring, sensor_rates, wired


def params(**changes):
    p = {'motor_ids': [11, 12, 13, 14], 'direction': [1, -1, 1, 1], 'swap_motor_ids': [0, 0],
         'invert_motor': [0], 'missing_sensor': '', 'sensor_rate_hz': [0.0],
         'sensors': ['elbow', 'hand'], 'ft_rate_hz': 1000.0, 'q0_rad': [0.0] * 4}
    p.update(changes)
    return p


def test_swapped_ids_sit_on_each_others_joints_and_inverted_joints_flip():
    ids, directions = wired(params(swap_motor_ids=[12, 14], invert_motor=[2, 3]))
    assert ids == [11, 14, 13, 12]
    assert directions == [1, 1, -1, 1]  # joint 2 was mounted -1: inverted it is +1
    assert wired(params()) == ([11, 12, 13, 14], [1, -1, 1, 1])


def test_sensor_rates_per_sensor():
    assert sensor_rates(params()) == {'elbow': 1000.0, 'hand': 1000.0}
    assert sensor_rates(params(sensor_rate_hz=[500.0, 100.0])) == {'elbow': 500.0,
                                                                   'hand': 100.0}


@pytest.mark.parametrize('change, name', [
    ({'swap_motor_ids': [11, 99]}, 'swap_motor_ids'),
    ({'swap_motor_ids': [11, 11]}, 'swap_motor_ids'),
    ({'invert_motor': [5]}, 'invert_motor'),
    ({'missing_sensor': 'wrist'}, 'missing_sensor'),
    ({'sensor_rate_hz': [100.0]}, 'sensor_rate_hz'),
    ({'q0_rad': [0.0, 0.0]}, 'q0_rad'),
])
def test_bad_miswiring_is_refused_by_name(change, name):
    with pytest.raises(ParameterError, match=name):
        check_miswiring(params(**change))
