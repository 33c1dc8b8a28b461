"""`exo-teleop ctl jog JOINT --torque T --for S`: a bounded torque pulse on one joint, through
the controller's jog (core/jog.py), with the joint's motion it caused; `ctl zero`:
/motor_driver/zero. Commissioning steps one at a time (docs/devices.md, "First run")."""

import math
import time

from ..core.names import JOINT_NAMES

SETTLE_S = 0.2  # after the jog, before the joint's position is read again


def joint_of(text: str) -> str:
    """A joint by its number (1-4, chain order) or its name; ValueError naming the choices."""
    if text.isdigit() and 1 <= int(text) <= len(JOINT_NAMES):
        return JOINT_NAMES[int(text) - 1]
    if text in JOINT_NAMES:
        return text
    raise ValueError(f'jog: JOINT must be 1-{len(JOINT_NAMES)} or one of '
                     f'{", ".join(JOINT_NAMES)}, got {text!r}')


def check_jog(args: list[str], torque_nm, for_s) -> tuple[str, float, float]:
    """(joint, torque [N m], duration [s]) of `jog JOINT --torque T --for S`, or ValueError."""
    from ..core.jog import JOG_MAX_S
    if len(args) != 1 or torque_nm is None or for_s is None:
        raise ValueError('usage: exo-teleop ctl jog JOINT --torque T --for S')
    if not math.isfinite(torque_nm):
        raise ValueError(f'jog: --torque must be finite, got {torque_nm}')
    if not 0.0 < for_s <= JOG_MAX_S:
        raise ValueError(f'jog: --for must be in (0, {JOG_MAX_S:g}] s, got {for_s:g}')
    return joint_of(args[0]), torque_nm, for_s


def newest_position(session, joint: str, wait_s: float) -> float:
    """The joint's newest position [rad] on /exo/joint_states, heard within wait_s."""
    from sensor_msgs.msg import JointState
    heard = []
    sub = session.node.create_subscription(
        JointState, '/exo/joint_states',
        lambda m: heard.append(m.position[list(m.name).index(joint)]), 10)
    try:
        end = time.monotonic() + wait_s
        while not heard and time.monotonic() < end:
            session.rclpy.spin_once(session.node, timeout_sec=0.05)
        end = time.monotonic() + 0.1  # then the newest of what is queued
        while time.monotonic() < end:
            session.rclpy.spin_once(session.node, timeout_sec=0.02)
    finally:
        session.node.destroy_subscription(sub)
    if not heard:
        raise ValueError(f'jog: no /exo/joint_states in {wait_s:g} s')
    return heard[-1]


def jog(session, joint: str, torque_nm: float, for_s: float) -> int:
    """Refused above the driver's torque limit; else the pulse and the motion it caused."""
    limit = session.get('motor_driver', ['torque_limit_nm'])['torque_limit_nm']
    if limit is not None and abs(torque_nm) > limit:
        print(f'jog: refused: |{torque_nm:g}| N m is above motor_driver.torque_limit_nm '
              f'{limit:g} N m')
        return 1
    before = newest_position(session, joint, session.timeout_s)
    from ..nodes.common import set_remote_parameters
    results = session._answer(set_remote_parameters(
        session.node, 'controller', {'jog_joint': joint, 'jog_torque_nm': float(torque_nm),
                                     'jog_for_s': float(for_s)}, session.timeout_s,
        spin=session.spin))
    refused = [reason for ok, reason in results if not ok]
    if refused:
        print(f'jog: refused by the controller: {refused[0]}')
        return 1
    time.sleep(for_s + SETTLE_S)
    after = newest_position(session, joint, session.timeout_s)
    print(f'jog {joint}: {torque_nm:+g} N m for {for_s:g} s: moved {after - before:+.4f} rad '
          f'({before:.4f} -> {after:.4f})')
    return 0
