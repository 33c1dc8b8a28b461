"""motor_driver against mock_hardware in one process (python-can virtual bus).

Rates are lowered to 250 Hz so that one Python process on 2 cores keeps up; the logic under
test does not depend on the rate.
"""

import itertools
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.parameter import Parameter
from ros_helpers import Graph, Recorder, call, enable_motors, wait_for
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from exo_teleop.core.tables import JOINT_NAMES
from exo_teleop.devices import mit
from exo_teleop.nodes.common import ParameterError
from exo_teleop.nodes.mock_hardware import MockHardware
from exo_teleop.nodes.motor_driver import MotorDriver

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone

TORQUE_QUANTUM = 130.0 / 4095  # AK10-9 torque field resolution [N m]
_channels = itertools.count()


def driver_params(channel, **extra):
    values = {'can_interface': 'virtual', 'can_channel': channel, 'rate_hz': 250.0,
              'command_timeout_s': 0.1, **extra}
    return [Parameter(k, value=v) for k, v in values.items()]


@pytest.fixture
def rig(ros, request):
    """Mock + driver on a fresh virtual channel. The emulated firmware shares this process's
    GIL, so replies can be late by tens of ms under load: tests tolerate 0.2 s of silence
    unless they ask for the default 20 ms (indirect parameter: driver parameter overrides)."""
    channel = f'test_{next(_channels)}'
    mock = MockHardware(parameter_overrides=[
        Parameter('can_interface', value='virtual'), Parameter('can_channel', value=channel),
        Parameter('sensors', value=['elbow']), Parameter('elbow.port', value=0),
        Parameter('rate_hz', value=500.0)])
    extra = {'silent_timeout_s': 0.2, **getattr(request, 'param', {})}
    driver = MotorDriver(parameter_overrides=driver_params(channel, **extra))
    probe = rclpy.create_node('probe')
    graph = Graph(mock, driver, probe)
    states = Recorder(probe, JointState, '/exo/joint_states')
    diagnostics = Recorder(probe, DiagnosticArray, '/diagnostics')
    command_pub = probe.create_publisher(JointState, '/exo/command', 10)
    rig = type('Rig', (), {})()
    rig.mock, rig.driver, rig.probe, rig.states, rig.diagnostics = (mock, driver, probe, states,
                                                                    diagnostics)

    def command(torques, names=JOINT_NAMES):
        msg = JointState(name=list(names), effort=[float(t) for t in torques])
        command_pub.publish(msg)
    rig.command = command
    rig.channel = channel
    assert wait_for(lambda: len(states.messages) > 5), 'no joint states from the driver'
    yield rig
    graph.close()


def applied(rig):
    return np.array(rig.mock.bank.joint_torques(rig.mock.motor_ids))


def is_zero(tau):
    """Zero torque as the protocol carries it: 0 N m is not a code point of the 12-bit field
    (mid-scale 2047 decodes to -0.016 N m), so 'zero' means within one quantum."""
    return bool(np.all(np.abs(tau) <= TORQUE_QUANTUM))


def hold_command(rig, torques, seconds):
    """Publish the command every 10 ms for `seconds`; returns the applied torques seen."""
    seen = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rig.command(torques)
        time.sleep(0.01)
        seen.append(applied(rig))
    return np.array(seen)


def command_until_applied(rig, torques, names=JOINT_NAMES, expected=None, timeout_s=3.0):
    """Publish every 10 ms until the motors apply `expected` (default: the command)."""
    expected = np.asarray(torques if expected is None else expected, dtype=float)
    end = time.monotonic() + timeout_s
    # asserts what was read in the loop: a host stall after it would let the emulated
    # firmware's 100 ms CAN timeout zero the torque before a second read
    seen = applied(rig)
    while time.monotonic() < end and not np.allclose(seen, expected, atol=TORQUE_QUANTUM):
        rig.command(torques, names=names)
        time.sleep(0.01)
        seen = applied(rig)
    np.testing.assert_allclose(seen, expected, atol=TORQUE_QUANTUM)


def test_joint_states_report_the_plant(rig):
    assert wait_for(lambda: len(rig.states.messages) > 20)
    msg = rig.states.last
    assert list(msg.name) == list(JOINT_NAMES)
    np.testing.assert_allclose(msg.position, rig.mock.plant.q, atol=2e-3)
    assert msg.header.stamp.sec > 0


def test_enable_then_torque_reaches_the_motors_clipped_to_the_limit(rig):
    assert enable_motors(rig.probe).success
    # within limits: applied torque = command to one quantum
    command_until_applied(rig, [0.5, -1.5, 0.8, 0.3])
    # over the limit: clipped to 20 N m, never more
    seen = hold_command(rig, [50.0, -80.0, 0.0, 0.0], 0.2)
    assert np.abs(seen).max() <= 20.0 + TORQUE_QUANTUM
    assert seen[:, 0].max() > 20.0 - TORQUE_QUANTUM  # reached the limit before the speed limit
    assert seen[:, 1].min() < -20.0 + TORQUE_QUANTUM
    assert call(rig.probe, Trigger, '/motor_driver/disable').success
    assert wait_for(lambda: is_zero(applied(rig)), 2.0)


def test_speed_limit_removes_accelerating_torque(rig):
    """4 N m on joint 1 would reach ~3.1 rad/s (4 = 1.5 + 0.8 v); the driver holds ~1 rad/s.

    Bound on the median speed once at the limit: 1 rad/s + four 4 ms cycles (state age +
    reply latency) of 4 N m on 0.086 kg m^2 (link + armature) = 1.74 rad/s. The median, not
    the max: during a host stall the motor keeps its last command (the exact rule is tested in
    test/core/test_safety.py).
    """
    assert enable_motors(rig.probe).success
    n0 = len(rig.states.messages)
    hold_command(rig, [4.0, 0.0, 0.0, 0.0], 1.2)
    speeds = np.array([m.velocity[0] for m in rig.states.messages[n0:]])
    assert speeds.max() > 0.9  # it did get to the limit
    at_limit = speeds[np.argmax(speeds > 0.9):]
    assert np.median(at_limit) < 1.0 + 4 * 0.004 * 4.0 / 0.086
    call(rig.probe, Trigger, '/motor_driver/disable')


def test_stale_command_gives_zero_torque(rig):
    assert enable_motors(rig.probe).success
    command_until_applied(rig, [1.0, 1.0, 1.0, 1.0])
    assert wait_for(lambda: is_zero(applied(rig)), 1.0)  # timeout 0.1 s, no command
    assert rig.driver.stale


def test_bad_commands_are_counted_and_never_forwarded(rig):
    assert enable_motors(rig.probe).success
    before = rig.driver.commands_rejected
    for _ in range(10):
        rig.command([1.0, 2.0, 3.0], names=JOINT_NAMES[:3])  # a joint missing
        rig.command([float('nan'), 0.0, 0.0, 0.0])
        time.sleep(0.01)
    # 20 bad commands sent; the subscription (depth 10) may drop some while the host stalls
    assert wait_for(lambda: rig.driver.commands_rejected >= before + 10, 2.0)
    assert is_zero(applied(rig))
    # names in another order are reordered by name
    command_until_applied(rig, [0.4, 0.3, 0.2, 0.1], names=list(reversed(JOINT_NAMES)),
                          expected=[0.1, 0.2, 0.3, 0.4])


@pytest.mark.parametrize('rig', [{'silent_timeout_s': 0.02, 'rate_hz': 100.0}], indirect=True)
def test_silent_motor_faults_every_motor_to_zero_within_the_timeout_and_a_cycle(rig):
    """With the default 20 ms at 100 Hz: faulted within 20 ms + one 10 ms cycle, so at most 3
    non-zero commands after the silence. The emulated firmware shares this process's GIL:
    a slow reply can fault the chain before motor 2 goes silent; such an attempt is
    repeated."""
    for _attempt in range(3):
        rig.mock.set_parameters([Parameter('fault_silent_motor', value=0)])
        assert enable_motors(rig.probe).success
        command_until_applied(rig, [1.0, 1.0, 1.0, 1.0])
        if rig.driver.fault:
            continue
        rig.mock.set_parameters([Parameter('fault_silent_motor', value=2)])
        hold_command(rig, [1.0, 1.0, 1.0, 1.0], 0.3)
        if 'motor 2' in rig.driver.fault:
            break
    assert 'motor 2' in rig.driver.fault and 'silent' in rig.driver.fault
    assert rig.driver.last_torque == [0.0] * 4
    # the silent motor cannot hear us (it keeps its last command); every other one is at zero
    assert is_zero(np.delete(applied(rig), 1))
    # count the non-zero commands motor 1 got after motor 2's last reply (the firmware logs a
    # frame only when it answers it; a silent motor logs none): at most 3 cycles (the 20 ms
    # of silence are two 10 ms cycles, then the one that sees it)
    t_silent = rig.mock.bank.motors[2].received[-1][0]
    history = list(rig.mock.bank.motors[1].received)
    after = [t for stamp, t in history if stamp > t_silent]
    nonzero = list(itertools.takewhile(lambda t: abs(t) > TORQUE_QUANTUM, after))
    assert len(nonzero) <= 3, nonzero
    assert wait_for(lambda: any(s.level == DiagnosticStatus.ERROR for m in
                                rig.diagnostics.messages for s in m.status
                                if s.name.startswith('motor_driver')), 2.0)
    # recovery only by ~/enable, once the motor answers again
    rig.mock.set_parameters([Parameter('fault_silent_motor', value=0)])
    hold_command(rig, [1.0, 1.0, 1.0, 1.0], 0.2)
    assert rig.driver.fault and is_zero(applied(rig))
    assert enable_motors(rig.probe).success
    command_until_applied(rig, [1.0, 1.0, 1.0, 1.0])


def test_reply_error_code_faults(rig):
    assert enable_motors(rig.probe).success
    rig.mock.set_parameters([Parameter('fault_error_code', value=2)])  # the code first,
    rig.mock.set_parameters([Parameter('fault_error_motor', value=3)])  # then the motor
    hold_command(rig, [1.0, 1.0, 1.0, 1.0], 0.3)
    assert 'motor 3' in rig.driver.fault and 'over-current' in rig.driver.fault
    assert is_zero(applied(rig))


def test_garbage_frames_are_counted_and_the_driver_keeps_running(rig):
    rig.mock.set_parameters([Parameter('fault_garbage', value=True)])
    cycles = rig.driver.cycles
    assert wait_for(lambda: rig.driver.chain.malformed_frames >= 3
                    and rig.driver.chain.unknown_id_frames >= 3, 3.0)
    time.sleep(0.5)
    assert rig.driver.cycles > cycles + 50
    assert not rig.driver.fault


def test_zero_refused_while_enabled(rig):
    assert enable_motors(rig.probe).success
    assert not call(rig.probe, Trigger, '/motor_driver/zero').success
    call(rig.probe, Trigger, '/motor_driver/disable')
    assert call(rig.probe, Trigger, '/motor_driver/zero').success
    assert wait_for(lambda: rig.states.last is not None
                    and abs(rig.states.last.position[1]) < 1e-3, 2.0)  # joint 2 was at 0.3


def test_runtime_limit_change_is_validated(rig):
    result = rig.driver.set_parameters([Parameter('torque_limit_nm', value=-1.0)])[0]
    assert not result.successful and 'torque_limit_nm' in result.reason
    assert rig.driver.set_parameters([Parameter('torque_limit_nm', value=5.0)])[0].successful
    result = rig.driver.set_parameters([Parameter('rate_hz', value=10.0)])[0]
    assert not result.successful  # read-only
    # limits are only tightened at run time: back up to the start value yes, above it no
    start = rig.driver.start_limits['torque_limit_nm']
    assert rig.driver.set_parameters([Parameter('torque_limit_nm', value=start)])[0].successful
    result = rig.driver.set_parameters([Parameter('torque_limit_nm', value=3.0 * start)])[0]
    assert not result.successful and 'above its value at start' in result.reason
    assert rig.driver.get_parameter('torque_limit_nm').value == start
    result = rig.driver.set_parameters([Parameter('velocity_limit_rad_s', value=60.0)])[0]
    assert not result.successful and 'velocity_limit_rad_s' in result.reason
    # a torque over the limit still arrives clipped at the (unchanged) limit
    assert rig.driver.safety.params.limits.torque_limit_nm == start


# 0.5 s: this one-process graph can deliver a command 0.3 s late on a slow host, and the fresh
# ones must pass
@pytest.mark.parametrize('rig', [{'command_timeout_s': 0.5}], indirect=True)
def test_a_command_answering_an_old_joint_state_is_never_applied(rig):
    """The watchdog judges the stamp (the joint state a command answers), not the arrival:
    a backlog delivered late must not bring old torques back."""
    from builtin_interfaces.msg import Time
    assert enable_motors(rig.probe).success
    timeout_s = rig.driver.get_parameter('command_timeout_s').value

    def stamped(torques, age_s):
        t = time.time() - age_s
        msg = JointState(name=list(JOINT_NAMES), effort=[float(x) for x in torques])
        msg.header.stamp = Time(sec=int(t), nanosec=int((t % 1.0) * 1e9))
        return msg
    publisher = rig.probe.create_publisher(JointState, '/exo/command', 10)
    seen = []
    end = time.monotonic() + 0.5
    while time.monotonic() < end:  # 3 x the timeout old: rejected every time
        publisher.publish(stamped([1.0, 0.0, 0.0, 0.0], 3.0 * timeout_s))
        time.sleep(0.01)
        seen.append(applied(rig))
    assert is_zero(np.array(seen)), np.abs(seen).max()
    assert rig.driver.commands_stale > 10
    received = rig.driver.commands_received
    end = time.monotonic() + 2.0  # fresh stamps: applied
    seen = applied(rig)
    while time.monotonic() < end and not np.allclose(seen, [1.0, 0, 0, 0], atol=TORQUE_QUANTUM):
        publisher.publish(stamped([1.0, 0.0, 0.0, 0.0], 0.0))
        time.sleep(0.01)
        seen = applied(rig)
    np.testing.assert_allclose(seen, [1.0, 0.0, 0.0, 0.0], atol=TORQUE_QUANTUM)
    # accepted as commands (the old ones still queued may be counted stale after this point)
    assert rig.driver.commands_received > received


def frame_torque_nm(data: bytes) -> float:
    """The t_ff field of an MIT command frame, decoded by hand (12 bits over +-65 N m)."""
    return ((data[6] & 0x0F) << 8 | data[7]) * 130.0 / 4095 - 65.0


@pytest.mark.parametrize('rig', [{'velocity_limit_rad_s': 50.0}], indirect=True)
def test_a_lowered_torque_limit_applies_to_the_next_frame(rig):
    import can
    assert enable_motors(rig.probe).success
    with can.Bus(interface='virtual', channel=rig.channel) as bus:
        def next_frame_to_motor_1():
            end = time.monotonic() + 2.0
            while time.monotonic() < end:
                msg = bus.recv(timeout=0.1)
                if msg is not None and msg.arbitration_id == 1 and len(msg.data) == 8 \
                        and bytes(msg.data[:7]) != b'\xff' * 7:
                    return frame_torque_nm(bytes(msg.data))
            raise AssertionError('no frame to motor 1')
        end = time.monotonic() + 2.0  # until the command is on the bus
        before = 0.0
        while abs(before) < 9.0 and time.monotonic() < end:
            rig.command([10.0, 0.0, 0.0, 0.0])
            before = next_frame_to_motor_1()
        assert rig.driver.set_parameters([Parameter('torque_limit_nm', value=2.0)])[0].successful
        while bus.recv(timeout=0.0) is not None:  # frames sent before the change returned
            pass
        after = next_frame_to_motor_1()
    assert abs(before) == pytest.approx(10.0, abs=TORQUE_QUANTUM)
    assert abs(after) == pytest.approx(2.0, abs=TORQUE_QUANTUM)


def test_joint_limits_can_only_be_tightened_at_run_time(rig):
    start_min = list(rig.driver.get_parameter('q_min_rad').value)
    start_max = list(rig.driver.get_parameter('q_max_rad').value)
    wider = [start_min[0] - 0.1, *start_min[1:]]
    result = rig.driver.set_parameters([Parameter('q_min_rad', value=wider)])[0]
    assert not result.successful and 'q_min_rad: joint 1' in result.reason
    assert 'only be tightened' in result.reason
    result = rig.driver.set_parameters([Parameter('q_max_rad', value=[v + 0.1
                                                                      for v in start_max])])[0]
    assert not result.successful and 'q_max_rad' in result.reason
    tighter = [v - 0.1 for v in start_max]
    assert rig.driver.set_parameters([Parameter('q_max_rad', value=tighter)])[0].successful
    np.testing.assert_allclose(rig.driver.safety.params.limits.q_max_rad, tighter)
    # back to the start value is allowed; the lower limit above the upper one is not
    assert rig.driver.set_parameters([Parameter('q_max_rad', value=start_max)])[0].successful
    result = rig.driver.set_parameters([Parameter('q_min_rad', value=[v + 0.01
                                                                      for v in start_max])])[0]
    assert not result.successful


@pytest.mark.parametrize('extra,name', [
    ({'can_interface': 'pcan_usb'}, 'can_interface'),
    ({'motor_ids': [1, 2, 2, 4]}, 'motor_ids'),
    ({'torque_limit_nm': 0.0}, 'torque_limit_nm'),
    ({'direction': [1, 1, 2, 1]}, 'direction'),
    ({'transmission_ratio': [1.0, 1.0, 1.0]}, 'transmission_ratio'),
])
def test_bad_parameters_refused_at_start(ros, extra, name):
    with pytest.raises(ParameterError, match=name):
        MotorDriver(parameter_overrides=driver_params('bad', **extra))


@pytest.mark.parametrize('rig', [{'stiffness_nm_rad': [20.0] * 4, 'damping_nm_s_rad': [1.0] * 4,
                                  'command_timeout_s': 0.5}], indirect=True)
def test_firmware_gains_pull_towards_the_command_position_within_the_limit(rig):
    """MIT kp/kd from the driver's gains, p_des relative to the motor's own position."""
    assert enable_motors(rig.probe).success
    pub = rig.probe.create_publisher(JointState, '/exo/command', 10)
    q_now = np.array(rig.states.last.position)
    target = q_now + np.array([0.05, -0.05, 0.05, -0.05])

    def send(position, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            pub.publish(JointState(name=list(JOINT_NAMES), effort=[0.0] * 4,
                                   position=[float(x) for x in position],
                                   velocity=[0.0] * 4))
            time.sleep(0.01)
    send(target, 1.0)  # well past the 0.2 s fade-in (25 cycles or more: up to 3 s here)
    motor = rig.mock.bank.motors[1]
    assert wait_for(lambda: send(target, 0.02) or abs(motor.command.kp - 20.0) <= 0.2, 2.0)
    assert motor.command.kp == pytest.approx(20.0, abs=0.2)  # 12-bit field over 0..500
    assert motor.command.kd == pytest.approx(1.0, abs=0.01)
    # the firmware's error is the joint error (ratio 1, direction +1)
    with rig.mock.bank.lock:
        error = motor.command.p - motor._reported_p()
    assert error == pytest.approx(target[0] - rig.mock.plant.q[0], abs=0.01)
    # a target 2 rad away would need 40 N m: bounded to the 20 N m limit at the state the
    # driver had (its last reply). Each frame to motor 1 is decoded and its MIT torque
    # kp (p_des - p) + kd (v_des - v) + t_ff evaluated there; the firmware applies it at its
    # own state, which moved since by one cycle, or by a stall of the host (a check of the
    # applied torque against 20 + 0.5 N m failed once on a stall: 21.4 N m)
    chain = rig.driver.chain
    at_used_state_nm = []
    send_frame = chain._send

    def decode_and_send(i, data):
        if i == 0 and bytes(data) not in mit.SPECIAL_FRAMES:
            st, cmd = chain.states[0], mit.decode_command(data, chain.configs[0].ranges)
            at_used_state_nm.append(cmd.kp * (cmd.p - st.motor_p_raw)
                                    + cmd.kd * (cmd.v - st.qd_rad_s) + cmd.t_ff)
        send_frame(i, data)
    chain._send = decode_and_send
    far = np.clip(q_now + 2.0, None, np.array(rig.driver.limits.q_max_rad))
    try:
        send(far, 0.3)
    finally:
        chain._send = send_frame
    assert len(at_used_state_nm) >= 10, len(at_used_state_nm)
    # within the limit up to the fields' quanta (kp 0.12 N m/rad over a 1 rad error), and
    # the limit was what bounded it
    assert np.abs(at_used_state_nm).max() <= 20.0 + 0.2, max(at_used_state_nm)
    assert np.abs(at_used_state_nm).max() >= 19.5, max(at_used_state_nm)
    # without a position the gains fade out: pure torque (kp = kd = 0) again. The fade runs
    # on the driver's cycles (at most two periods each: no jump after a stall), so its 0.2 s
    # take 25 cycles whatever the host does: up to 3 s of wall time here
    def faded():
        rig.command([0.0] * 4)
        return motor.command.kp == 0.0 and motor.command.kd == 0.0
    assert wait_for(faded, 3.0, 0.01), (motor.command.kp, motor.command.kd)


def test_a_bus_that_fails_under_the_loop_faults_once_and_the_loop_keeps_running(rig):
    """The socketcand peer gone (BrokenPipeError on send): zero torque latched, the reason said
    once, every later failure counted; once the bus is back, zero torque goes out until
    ~/enable."""
    assert enable_motors(rig.probe).success
    command_until_applied(rig, [1.0, 1.0, 1.0, 1.0])
    bus = rig.driver.chain.buses[rig.channel]
    healthy_send = bus.send

    def broken_send(msg, timeout=None):
        raise BrokenPipeError(32, 'Broken pipe')
    bus.send = broken_send
    assert wait_for(lambda: rig.driver.bus_errors >= 10, 3.0)
    assert 'send failed' in rig.driver.fault and rig.channel in rig.driver.fault
    cycles = rig.driver.cycles
    assert wait_for(lambda: rig.driver.cycles > cycles + 20, 3.0)  # the loop did not die
    refused = call(rig.probe, Trigger, '/motor_driver/disable')  # a service says why
    assert not refused.success and 'send failed' in refused.message \
        and 'not sent' in refused.message, refused.message
    assert not rig.driver.enabled
    bus.send = healthy_send
    hold_command(rig, [1.0, 1.0, 1.0, 1.0], 0.3)
    assert rig.driver.fault and is_zero(applied(rig))
    assert enable_motors(rig.probe).success
    command_until_applied(rig, [1.0, 1.0, 1.0, 1.0])
