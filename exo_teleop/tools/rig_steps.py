"""The steps of `exo-teleop rig check`, on the devices themselves (python-can and RDT over
UDP; no ROS): each returns Step(name, status, value, fix). The motors are in motor mode
only while a step moves them, every torque is clipped to the rig's torque limit, and a joint
faster than the check's speed limit ends the step at zero torque.
"""

import json
import math
import subprocess
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import can
import numpy as np

from ..core.commissioning import MODEL, PulseParams, gravity_torque, judge_pulse
from ..core.plant import PlantParams
from ..core.tables import JOINT_NAMES
from ..devices import mit, rdt
from ..devices.datagram import UdpEndpoint
from ..devices.errors import MalformedFrameError

CYCLE_S = 0.002  # the check's command cycle (500 Hz)
REST_VELOCITY_RAD_S = 0.2  # a reply at rest above this: not at rest
REST_TORQUE_NM = 0.5  # ... or applying torque outside motor mode
TEMPERATURE_RANGE_C = (0, 90)


@dataclass
class Step:
    """One line of the report: status pass | fail | skip, the measured value, the fix."""

    step: str
    status: str
    value: str
    fix: str = ''

    def line(self) -> str:
        text = f'{self.step:<22} {self.status.upper():<4}  {self.value}'
        return text + (f'\n{"":<28}fix: {self.fix}' if self.fix else '')


def report(steps: list[Step], meta: dict) -> dict:
    """The JSON report: what was checked, every step, the result."""
    failed = [s.step for s in steps if s.status == 'fail']
    return {**meta, 'result': 'fail' if failed else 'pass', 'failed': failed,
            'steps': [asdict(s) for s in steps]}


# -- CAN interface --------------------------------------------------------------------------
def socketcan_link(ip_json: str, channel: str) -> dict:
    """{'up', 'bitrate', 'state'} of a CAN interface from `ip -details -json link show`."""
    links = json.loads(ip_json or '[]')
    link = next((x for x in links if x.get('ifname') == channel), None)
    if link is None:
        return {'up': False, 'bitrate': None, 'state': 'absent'}
    info = link.get('linkinfo', {}).get('info_data', {})
    return {'up': 'UP' in link.get('flags', []) or link.get('operstate') == 'UP',
            'bitrate': info.get('bittiming', {}).get('bitrate'), 'state': info.get('state', '')}


def check_socketcan(channel: str, bitrate: int) -> Step:
    """The kernel's CAN interface: present, up, at `bitrate`, not bus-off."""
    fix_up = (f'sudo ip link set {channel} up type can bitrate {bitrate} '
              f'(the adapter\'s driver loaded first, e.g. gs_usb)')
    if not Path(f'/sys/class/net/{channel}').exists():
        return Step('CAN interface', 'fail', f'no network interface {channel}', fix_up)
    try:
        out = subprocess.run(['ip', '-details', '-json', 'link', 'show', channel],
                             capture_output=True, text=True, timeout=5, check=True).stdout
    except (OSError, subprocess.SubprocessError) as err:
        return Step('CAN interface', 'fail', f'cannot read {channel} ({err})',
                    'install iproute2 (ip)')
    link = socketcan_link(out, channel)
    if not link['up']:
        return Step('CAN interface', 'fail', f'{channel} is down', fix_up)
    if link['bitrate'] != bitrate:
        return Step('CAN interface', 'fail', f'{channel} at {link["bitrate"]} bit/s, the rig '
                    f'needs {bitrate}', f'sudo ip link set {channel} down; {fix_up}')
    if link['state'] in ('BUS-OFF', 'ERROR-PASSIVE'):
        return Step('CAN interface', 'fail', f'{channel} {link["state"]}',
                    'check the termination (120 ohm at both ends) and the wiring, then '
                    f'sudo ip link set {channel} down && {fix_up}')
    return Step('CAN interface', 'pass', f'{channel} up at {bitrate} bit/s, {link["state"]}')


def check_socketcand(host: str, port: int, channel: str, bus_open: bool, error: str) -> Step:
    """A socketcand daemon (the mock's, or a remote CAN host): reached, channel open."""
    if not bus_open:
        return Step('CAN interface', 'fail', f'socketcand {host}:{port} {channel}: {error}',
                    'start the socketcand daemon (or the mock) and check host and port')
    return Step('CAN interface', 'pass', f'socketcand {host}:{port} channel {channel} open '
                '(its bit rate is set on the daemon\'s host: not visible here)')


# -- motors ---------------------------------------------------------------------------------
def scan_ids(bus: can.BusABC, ids: list[int], ranges: mit.MotorRanges,
             wait_s: float = 0.1) -> dict[int, mit.MitReply]:
    """{id: reply} of the motors that answer a zero-torque frame (no motor mode: nothing
    moves), one frame to each of `ids`."""
    for motor_id in ids:
        bus.send(can.Message(arbitration_id=motor_id, is_extended_id=False,
                             data=mit.torque_command(0.0, ranges)))
    replies, end = {}, time.monotonic() + wait_s
    while (left := end - time.monotonic()) > 0:
        msg = bus.recv(left)
        if msg is None:
            break
        try:
            reply = mit.decode_reply(bytes(msg.data), ranges)
        except MalformedFrameError:
            continue
        replies[reply.motor_id] = reply
    return replies


def check_ids(configs, answered: dict, scanned: list[int]) -> Step:
    expected = {c.motor_id: c.joint for c in configs}
    missing = [m for m in expected if m not in answered]
    extra = sorted(set(answered) - set(expected))
    if missing:
        names = ', '.join(f'{m} ({expected[m]})' for m in missing)
        return Step('motor IDs', 'fail', f'no answer from {names}',
                    'check that motor\'s power, its CAN cable and termination, and its id '
                    '(motor_driver.motor_ids, in the motor\'s setup tool)')
    if extra:
        return Step('motor IDs', 'fail', f'ids {extra} answer, not in motor_driver.motor_ids '
                    f'{list(expected)}', 'give each motor of the rig its joint\'s id, or list '
                    'it in motor_driver.motor_ids')
    return Step('motor IDs', 'pass', f'{" ".join(map(str, expected))} answered; no other id in '
                f'{scanned[0]}..{scanned[-1]}')


def check_replies(configs, answered: dict) -> Step:
    """Every reply inside its field ranges (not pinned at an end), at rest, no error."""
    problems = []
    for cfg in configs:
        r, rng = answered[cfg.motor_id], cfg.ranges
        label = f'motor {cfg.motor_id} ({cfg.joint})'
        if abs(r.p) >= 0.999 * rng.p_max:
            problems.append(f'{label}: position {r.p:+.2f} rad at the end of +-{rng.p_max:g}')
        if abs(r.v) > REST_VELOCITY_RAD_S:
            problems.append(f'{label}: velocity {r.v:+.2f} rad/s at rest')
        if abs(r.t) > REST_TORQUE_NM:
            problems.append(f'{label}: torque {r.t:+.2f} N m outside motor mode')
        if not TEMPERATURE_RANGE_C[0] <= r.temperature_c <= TEMPERATURE_RANGE_C[1]:
            problems.append(f'{label}: temperature {r.temperature_c} C')
        if r.error:
            problems.append(f'{label}: error {r.error} '
                            f'({mit.ERROR_CODES.get(r.error, "unknown")})')
    if problems:
        return Step('reply ranges', 'fail', '; '.join(problems),
                    'the ranges (motor_driver p_max, v_max, t_max) must be the motor '
                    'firmware\'s; an error code: see the motor\'s manual, power-cycle it')
    worst = max(configs, key=lambda c: abs(answered[c.motor_id].p) / c.ranges.p_max)
    return Step('reply ranges', 'pass', f'every field in range, at rest, no error (largest '
                f'position {answered[worst.motor_id].p:+.2f} of +-{worst.ranges.p_max:g} rad, '
                f'motor {worst.motor_id})')


def check_zero(q_read: np.ndarray, posture_rad: np.ndarray, tolerance_rad: float) -> Step:
    """The readings at the check posture: the zero offsets are set."""
    error = np.asarray(q_read) - posture_rad
    worst = int(np.argmax(np.abs(error)))
    if abs(error[worst]) > tolerance_rad:
        off = ', '.join(f'{JOINT_NAMES[i]} reads {q_read[i]:+.3f} rad (posture '
                        f'{posture_rad[i]:+.3f})' for i in np.flatnonzero(
                            np.abs(error) > tolerance_rad))
        return Step('zero offsets', 'fail', off,
                    'stand the rig at rig_check.posture_rad, zero the motors there '
                    '(exo-teleop ctl zero) and set motor_driver.zero_offset_rad to that '
                    'posture')
    return Step('zero offsets', 'pass', f'largest |q - posture| {abs(error[worst]):.3f} rad '
                f'({JOINT_NAMES[worst]}), within {tolerance_rad:g}')


class Mover:
    """Torque cycles on the chain at CYCLE_S, with the limits: torque clipped to
    torque_limit_nm, and a joint above max_velocity_rad_s stops the motion."""

    def __init__(self, chain, torque_limit_nm: float, max_velocity_rad_s: float):
        self.chain = chain
        self.torque_limit_nm = torque_limit_nm
        self.max_velocity_rad_s = max_velocity_rad_s
        self.too_fast = ''

    def read(self) -> np.ndarray:
        self.chain.send_torques([0.0] * len(self.chain.configs))
        self.chain.poll(0.05)
        return np.array([st.q_rad for st in self.chain.states])

    def run(self, law, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
        """law(t_s, q_read, qd_read) -> (torque [N m], damping [N m s/rad]) per joint, for
        duration_s in motor mode; returns (t_s, q_read) per cycle. Zero torque after."""
        n = len(self.chain.configs)
        times, readings = [], []
        self.chain.send_special(mit.ENTER_MOTOR_MODE)
        self.chain.poll(0.05)
        start = next_s = time.monotonic()
        try:
            while (t := time.monotonic() - start) < duration_s:
                q = np.array([st.q_rad for st in self.chain.states])
                qd = np.array([st.qd_rad_s for st in self.chain.states])
                times.append(t)
                readings.append(q)
                if np.max(np.abs(qd)) > self.max_velocity_rad_s:
                    worst = int(np.argmax(np.abs(qd)))
                    self.too_fast = f'{JOINT_NAMES[worst]} at {qd[worst]:+.2f} rad/s'
                    break
                torque, damping = law(t, q, qd)
                torque = np.clip(torque, -self.torque_limit_nm, self.torque_limit_nm)
                self.chain.send_commands(torque, q, np.zeros(n), np.zeros(n), damping)
                next_s += CYCLE_S
                self.chain.poll(max(0.0, min(next_s - time.monotonic(), CYCLE_S)))
                time.sleep(max(0.0, next_s - time.monotonic()))
        finally:
            self.chain.send_torques([0.0] * n)
            self.chain.send_special(mit.EXIT_MOTOR_MODE)
            self.chain.poll(0.05)
        return np.array(times), np.array(readings)


def check_direction(mover: Mover, joint: int, zero_rad: np.ndarray, pulse: PulseParams,
                    ids: list[int], model: PlantParams = MODEL) -> Step:
    """A pulse pair on one joint, judged against the model (core/commissioning.py) with the
    rig's friction (`model`)."""
    name, motor = f'direction {JOINT_NAMES[joint]}', ids[joint]
    n = len(ids)

    def law(t_s, q, qd):
        torque, damping = np.zeros(n), np.zeros(n)
        torque[joint] = pulse.torque_at(t_s)
        if torque[joint] == 0.0:
            damping[joint] = pulse.rest_damping_nm_s_rad
        return torque, damping
    t_s, q = mover.run(law, pulse.duration_s)
    if mover.too_fast:
        return Step(name, 'fail', f'stopped: {mover.too_fast} during the pulses',
                    'lower rig_check.pulse_torque_nm; check that the cable is on its pulley')
    verdict = judge_pulse(joint, t_s, q, zero_rad, pulse, model)
    fits = f'(RMS as configured {verdict.rms_rad["as configured"]:.3f} rad'
    configs = mover.chain.configs
    if verdict.best == 'reversed':
        directions = [c.direction for c in configs]
        directions[joint] *= -1
        return Step(name, 'fail', f'motor {motor} moves {JOINT_NAMES[joint]} the other way '
                    f'round: the readings fit the model reversed {fits}, reversed '
                    f'{verdict.rms_rad["reversed"]:.3f})',
                    f'set motor_driver.direction to {directions} (or remount the motor or '
                    'its cable)')
    if verdict.best != 'as configured':
        other = JOINT_NAMES.index(verdict.best.removeprefix('on '))
        swapped = list(ids)
        swapped[joint], swapped[other] = ids[other], ids[joint]
        return Step(name, 'fail', f'motor {motor} moves {JOINT_NAMES[other]}, not '
                    f'{JOINT_NAMES[joint]} {fits}, {verdict.best} '
                    f'{verdict.rms_rad[verdict.best]:.3f})',
                    f'motors {motor} and {ids[other]} are on each other\'s joints: set '
                    f'motor_driver.motor_ids to {swapped} (or exchange the cables); a rig '
                    'whose friction is not the model\'s can look like this too: with other '
                    'joints off the model as well, set rig_check.friction_* first')
    rms = verdict.rms_rad['as configured']
    size = f'moved {verdict.excursion_rad:.3f} rad, model {verdict.predicted_excursion_rad:.3f}'
    if rms > max(0.01, 0.3 * verdict.predicted_excursion_rad):
        return Step(name, 'fail', f'{size}: off the model by {rms:.3f} rad RMS',
                    'check the transmission ratio (motor_driver.transmission_ratio) and the '
                    'cable\'s tension; a rig whose friction is not the model\'s: measure it and '
                    'set rig_check.friction_coulomb_nm, friction_static_nm and '
                    'friction_viscous_nm_s_rad')
    blind = [label for label, seen in verdict.observable.items() if not seen]
    note = f'; not observable at this posture: {", ".join(blind)} (no gravity load: watch ' \
        f'`exo-teleop ctl jog {joint + 1}`)' if blind else ''
    return Step(name, 'pass', f'{size}, RMS {rms:.3f} rad{note}')


def check_gravity_hold(mover: Mover, model_state, hold_s: float, drift_limit_rad: float
                       ) -> Step:
    """Gravity compensation only, at the check's low limits: the drift of each joint."""
    t_s, q = mover.run(lambda t, q, qd: (gravity_torque(model_state, q), np.zeros(len(q))),
                       hold_s)
    drift = np.max(np.abs(q - q[0]), axis=0) if len(q) else np.zeros(len(JOINT_NAMES))
    worst = int(np.argmax(drift))
    value = f'largest drift {drift[worst]:.3f} rad ({JOINT_NAMES[worst]}) in ' \
        f'{t_s[-1] if len(t_s) else 0.0:.1f} s'
    if mover.too_fast or drift[worst] > drift_limit_rad:
        moved = ', '.join(f'{JOINT_NAMES[i]} {drift[i]:.3f} rad' for i in np.flatnonzero(
            drift > drift_limit_rad))
        return Step('gravity hold', 'fail', f'{value}: {mover.too_fast or moved}',
                    'gravity pulls a joint the other way than the model says (see the '
                    'direction steps), or the model\'s masses are not the rig\'s '
                    '(config/exo.urdf)')
    return Step('gravity hold', 'pass', f'{value}, within {drift_limit_rad:g}')


# -- F/T sensors ----------------------------------------------------------------------------
def stream(endpoint: UdpEndpoint, target: tuple, duration_s: float) -> list[rdt.RdtRecord]:
    """The records a sensor sends in duration_s after a start request (then stopped)."""
    endpoint.sendto(rdt.encode_request(rdt.CMD_START_REALTIME), target)
    records, end = [], time.monotonic() + duration_s
    while (left := end - time.monotonic()) > 0:
        got = endpoint.recv(left)
        if got is None:
            break
        try:
            records.append(rdt.decode_record(got[0]))
        except MalformedFrameError:
            continue
    endpoint.sendto(rdt.encode_request(rdt.CMD_STOP), target)
    return records


def check_sensor(name: str, target: tuple, cpf: float, cpt: float, rate_hz: float,
                 bias_force_n: float, duration_s: float = 1.0) -> Step:
    """Streams at rate_hz (within 10 %), and reads ~0 after its bias is set."""
    step = f'F/T {name}'
    where = f'{target[0]}:{target[1]}'
    with UdpEndpoint() as endpoint:
        records = stream(endpoint, target, duration_s)
        if not records:
            return Step(step, 'fail', f'no record from {where} in {duration_s:g} s',
                        f'check the sensor\'s power and network cable, ft_sensor.{name}.address '
                        f'and .port, and that its RDT output is on (its web page)')
        measured_hz = len(records) / duration_s
        if abs(measured_hz - rate_hz) > 0.1 * rate_hz:
            return Step(step, 'fail', f'{where} streams {measured_hz:.0f} Hz, the rig needs '
                        f'{rate_hz:g} Hz', f'set the RDT output rate to {rate_hz:g} Hz on the '
                        'sensor\'s web page (Communication), or rig_check.sensor_rate_hz')
        endpoint.sendto(rdt.encode_request(rdt.CMD_SET_BIAS), target)
        time.sleep(0.05)
        biased = stream(endpoint, target, 0.2)
    if not biased:
        return Step(step, 'fail', f'{where} stopped after its bias', 'power-cycle the sensor')
    wrench = np.mean([r.wrench(cpf, cpt) for r in biased], axis=0)
    force_n = float(np.linalg.norm(wrench[:3]))
    if not math.isfinite(force_n) or force_n > bias_force_n:
        return Step(step, 'fail', f'{measured_hz:.0f} Hz; |F| {force_n:.2f} N after its bias',
                    f'nothing may touch the sensor during the check; check ft_sensor.{name}.'
                    'counts_per_force against its calibration')
    return Step(step, 'pass', f'{where} at {measured_hz:.0f} Hz (rig {rate_hz:g}); bias set, '
                f'|F| {force_n:.2f} N')
