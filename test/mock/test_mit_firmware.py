"""The emulated firmware's CAN timeout: a motor that stops hearing commands stops its torque
(as a correctly configured real motor does), unless the timeout is off (a deaf motor)."""

import pytest

from exo_teleop.devices import mit
from exo_teleop.devices.motors import MotorConfig
from exo_teleop.mock.mit_firmware import EmulatedMotor

QUANTUM_NM = 130.0 / 4095


class Clock:
    t = 0.0

    def __call__(self):
        return self.t


def motor(can_timeout_s):
    clock = Clock()
    m = EmulatedMotor(MotorConfig(joint='elbow', motor_id=4, channel='x', direction=1,
                                  zero_offset_rad=0.0, transmission_ratio=1.0),
                      clock=clock, can_timeout_s=can_timeout_s)
    m.handle(b'\xff\xff\xff\xff\xff\xff\xff\xfc')  # enter motor mode
    m.handle(mit.encode_command(0.0, 0.0, 0.0, 0.0, 2.0, m.cfg.ranges))
    return m, clock


def test_no_command_for_the_timeout_means_no_torque_until_the_next():
    m, clock = motor(can_timeout_s=0.1)
    clock.t = 0.099
    assert m.motor_torque() == pytest.approx(2.0, abs=QUANTUM_NM)
    clock.t = 0.101
    assert m.motor_torque() == 0.0
    m.handle(mit.encode_command(0.0, 0.0, 0.0, 0.0, 2.0, m.cfg.ranges))
    assert m.motor_torque() == pytest.approx(2.0, abs=QUANTUM_NM)


def test_a_deaf_motor_keeps_its_last_command():
    m, clock = motor(can_timeout_s=0.0)
    clock.t = 100.0
    assert m.motor_torque() == pytest.approx(2.0, abs=QUANTUM_NM)


def test_a_silenced_motor_times_out_too():
    m, clock = motor(can_timeout_s=0.1)
    m.silent = True  # the injected fault: hears nothing, answers nothing
    m.handle(mit.encode_command(0.0, 0.0, 0.0, 0.0, 2.0, m.cfg.ranges))
    clock.t = 0.2
    assert m.motor_torque() == 0.0
