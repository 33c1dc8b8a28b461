"""The tracking circle and its IK joint reference."""

import numpy as np
import reference_model as ref

from exo_teleop.core.model import ExoModel
from exo_teleop.core.trajectory import CircleParams, CirclePath, JointReference


def test_ik_reference_puts_the_hand_on_the_circle():
    exo = ExoModel()
    params = CircleParams()
    reference = JointReference.circle(exo, params, 0.001)
    path = CirclePath(exo, params)
    centre = ref.point(np.array(params.q_home_rad), 'hand')
    np.testing.assert_allclose(path.centre_m, centre, atol=1e-12)
    for k in range(0, 9000, 250):
        row = reference.index(k)
        hand = ref.point(reference.q_ref[row], 'hand')
        np.testing.assert_allclose(hand, path.position(np.array([k * 0.001]))[0], atol=2e-4)
    # after the ramp: on a 5 cm circle in the y-z plane around the home hand position
    for k in range(1000, 5000, 100):
        hand = ref.point(reference.q_ref[reference.index(k)], 'hand')
        assert abs(np.linalg.norm(hand[1:] - centre[1:]) - 0.05) < 2e-4
        assert abs(hand[0] - centre[0]) < 2e-4


def test_reference_starts_at_rest_at_home():
    reference = JointReference.circle(ExoModel(), CircleParams(), 0.001)
    np.testing.assert_allclose(reference.q_ref[0], CircleParams().q_home_rad, atol=1e-6)
    assert np.abs(reference.qd_ref[0]).max() < 1e-3


def test_approach_starts_at_the_posture_and_joins_the_circle_smoothly():
    from exo_teleop.core.trajectory import ApproachThenCircle
    exo = ExoModel()
    table = JointReference.circle(exo, CircleParams(), 0.001)
    q_start = np.array([0.2, 0.1, -0.2, 0.8])
    path = ApproachThenCircle(table, q_start, 2.0)
    q0, qd0 = path.sample(0.0)
    np.testing.assert_allclose(q0, q_start)
    np.testing.assert_allclose(qd0, 0.0)
    q_end, _ = path.sample(2.0)
    np.testing.assert_allclose(q_end, table.q_ref[0], atol=1e-12)
    # the velocity is the derivative of the position (central differences)
    for t in (0.3, 1.0, 1.7):
        h = 1e-5
        fd = (path.sample(t + h)[0] - path.sample(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(path.sample(t)[1], fd, atol=1e-6)
    # after the approach: the circle table, time-shifted
    q_late, qd_late = path.sample(2.0 + 1.234)
    np.testing.assert_allclose(q_late, table.q_ref[1234])
    np.testing.assert_allclose(qd_late, table.qd_ref[1234])
