"""mock_hardware: arm scenarios and parameter validation."""

import numpy as np
import pytest
from rclpy.parameter import Parameter

from exo_teleop.core.human import HumanArmParams, random_smooth_motion
from exo_teleop.core.tables import default_limits
from exo_teleop.nodes.common import ParameterError
from exo_teleop.nodes.mock_hardware import MockHardware

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone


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


def test_the_seed_parameter_picks_the_arm_motion(ros):
    """`seed` reaches the arm (`--set mock_hardware.seed=N` on a bringup): one seed, one
    motion; another seed, another (2 s in, the random motion has left its rest posture).
    Judged on the arm's joint angles, a pure function of time: its cuff points share the
    arm's pinocchio data with the running plant thread (a CI run that read them from here
    got a torn value)."""
    def joint_angles(seed: int) -> np.ndarray:
        node = MockHardware(parameter_overrides=[
            Parameter('can_interface', value='virtual'), Parameter('can_channel', value='seed'),
            Parameter('sensors', value=['elbow']), Parameter('elbow.port', value=0),
            Parameter('scenario', value='random_smooth'), Parameter('seed', value=seed)])
        try:
            return node.arm.joint_positions(np.array([2.0]))[0]
        finally:
            node.close()
            node.destroy_node()
    first, again, other = joint_angles(3), joint_angles(3), joint_angles(7)
    np.testing.assert_array_equal(first, again)
    assert np.abs(first - other).max() > 1e-3, (first, other)


@pytest.mark.parametrize('name,value', [('scenario', 'dance'), ('can_interface', 'socketcan'),
                                        ('motor_ids', [1, 1, 2, 3]), ('sensors', ['knee'])])
def test_bad_parameters_refused(ros, name, value):
    with pytest.raises(ParameterError, match=name):
        MockHardware(parameter_overrides=[Parameter(name, value=value),
                                          Parameter('socketcand_port', value=0)])


def test_the_plant_times_when_torque_starts_and_stops(ros):
    """One 1 N m frame to motor 1 in motor mode: the plant applies it from its next step, and
    the emulated firmware stops it on its own CAN timeout (motor_can_timeout_s 0.1 s after the
    frame): one 'on' edge, then one 'off' edge 0.1 s after it within a plant step or two in
    plant time (the firmware's clock), and within 0.3 s in wall time (as on /diagnostics)."""
    import time

    import can

    from exo_teleop.devices import mit
    node = MockHardware(parameter_overrides=[
        Parameter('can_interface', value='virtual'), Parameter('can_channel', value='edges'),
        Parameter('sensors', value=['elbow']), Parameter('elbow.port', value=0),
        Parameter('scenario', value='idle'), Parameter('motor_can_timeout_s', value=0.1)])
    try:
        ranges = node.bank.motors[1].cfg.ranges
        with can.Bus(interface='virtual', channel='edges') as bus:
            bus.send(can.Message(arbitration_id=1, data=mit.ENTER_MOTOR_MODE,
                                 is_extended_id=False))
            time.sleep(0.05)
            assert list(node.torque_edges['on']) == []  # motor mode alone applies nothing
            sent_s = time.time()
            bus.send(can.Message(arbitration_id=1, data=mit.torque_command(1.0, ranges),
                                 is_extended_id=False))
            time.sleep(0.5)
        on, off = list(node.torque_edges['on']), list(node.torque_edges['off'])
        assert len(on) == 1 and len(off) == 1, (on, off)
        assert sent_s - 0.001 <= on[0] <= sent_s + 0.2  # a host stall may delay the step
        assert off[0] - on[0] <= 0.1 + 0.2
        # the timeout is the firmware's, on plant time (after a stall the plant catches up
        # faster than the wall clock: a CI run had the wall edges 82 ms apart)
        plant_on, plant_off = (list(node.torque_edges_plant[k]) for k in ('on', 'off'))
        assert 0.1 - 0.001 <= plant_off[0] - plant_on[0] <= 0.1 + 0.002, (plant_on, plant_off)
        assert not node.torque_on
    finally:
        node.close()
        node.destroy_node()


def test_the_truth_is_published_by_its_own_thread_at_truth_rate_hz(ros):
    """No executor spins the mock here: its truth comes from a thread of its own, at
    truth_rate_hz (50 Hz: 1 s gives about 50 joint states, each stamped with the wall clock,
    0.02 s apart at the median), and stops when the mock closes."""
    import time

    import rclpy
    from ros_helpers import Graph, Recorder, wait_for
    from sensor_msgs.msg import JointState
    node = MockHardware(parameter_overrides=[
        Parameter('can_interface', value='virtual'), Parameter('can_channel', value='truth'),
        Parameter('sensors', value=['elbow']), Parameter('elbow.port', value=0),
        Parameter('truth_rate_hz', value=50.0)])
    probe = rclpy.create_node('truth_probe')
    truth = Recorder(probe, JointState, '/mock/truth/joint_states')
    graph = Graph(probe)  # spins the probe only
    try:
        assert wait_for(lambda: truth.messages, 10.0), 'no truth without an executor'
        first = len(truth.messages)
        time.sleep(1.0)
        stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
                  for m in truth.messages[first:]]
        assert 25 <= len(stamps) <= 55, len(stamps)  # a host stall skips, never bunches
        assert float(np.median(np.diff(stamps))) == pytest.approx(0.02, abs=0.004)
        assert abs(stamps[-1] - time.time()) < 1.0
        node.close()
        time.sleep(0.2)
        after = len(truth.messages)
        time.sleep(0.3)
        assert len(truth.messages) == after  # the thread stopped with the mock
    finally:
        graph.close()
        node.close()
        node.destroy_node()
