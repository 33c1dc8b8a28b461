"""`exo-teleop rig check`: commission a rig, step by step, on its devices.

    exo-teleop rig check [--hardware real|mock] [--config FILE] [--set NODE.PARAM=VALUE]...
                         [--json FILE]

Stand the exoskeleton at rig_check.posture_rad (nobody wearing it: the check moves every
joint), with no bringup running (the check talks to the motors and sensors itself). In order:
the CAN interface (up, bit rate), the motor IDs (every configured one answers, no other in
1..scan_max_id), the replies' ranges, the zero offsets (the readings at the posture), the
direction of each joint (a pulse pair, judged against the model: core/commissioning.py), each
F/T sensor (its rate, its bias), and a gravity hold (gravity compensation only, the drift).
Each step prints pass or fail with what it measured and, on failure, what to fix; --json
writes the same as a report. Exit code 0 when every step passed, 1 when one failed, 2 for a
bad config.

`--hardware mock` starts mock_hardware wired as the config describes (its motor ids,
directions, zero offsets, sensors; `scenario: detached`, standing at the posture), with the
`--set mock_hardware.*` overrides on top: `swap_motor_ids`, `invert_motor`, `missing_sensor`,
`sensor_rate_hz` build it wrong on purpose.
"""

import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..core.commissioning import MODEL, PulseParams
from ..core.friction import FrictionParams
from ..core.plant import PlantParams
from ..core.tables import N_JOINTS, check_positive, check_vector
from ..paths import config_path
from . import rig_steps as steps

# the motor steps after the CAN interface, in order (skipped when what they need failed)
AFTER_CAN = ('motor IDs', 'reply ranges', 'zero offsets', 'direction', 'gravity hold')
MOCK_READY_S = 30.0  # the mock's start (imports pinocchio) on a loaded host
FRICTION = ('friction_coulomb_nm', 'friction_static_nm', 'friction_viscous_nm_s_rad')


@dataclasses.dataclass(frozen=True)
class RigCheckParams:
    """The `rig_check` section of the config."""

    posture_rad: tuple = (0.3, 0.8, 0.6, 1.2)  # where the rig stands (and was zeroed)
    posture_tolerance_rad: float = 0.05
    can_bitrate: int = 1_000_000
    scan_max_id: int = 16  # ids 1..this are asked; only the configured ones may answer
    pulse_torque_nm: float = 2.5
    pulse_s: float = 0.1
    rest_s: float = 0.4
    max_velocity_rad_s: float = 2.0  # a joint faster than this ends the step at zero torque
    sensor_rate_hz: float = 1000.0
    bias_force_n: float = 0.5  # |F| after the sensor's bias
    hold_s: float = 2.0
    hold_torque_nm: float = 3.0  # the gravity hold's torque limit
    drift_limit_rad: float = 0.02
    # the rig's joint friction (Bowden cables) that the direction steps' model assumes, per
    # joint; the model's (core/friction.py) unless measured on the rig
    friction_coulomb_nm: tuple = MODEL.friction.coulomb_nm
    friction_static_nm: tuple = MODEL.friction.static_nm
    friction_viscous_nm_s_rad: tuple = MODEL.friction.viscous_nm_s_rad

    def __post_init__(self):
        check_vector('rig_check.posture_rad', self.posture_rad, N_JOINTS)
        for f in dataclasses.fields(self):
            if f.name not in ('posture_rad', 'can_bitrate', 'scan_max_id') + FRICTION:
                check_positive(f'rig_check.{f.name}', getattr(self, f.name))
        if not 1 <= self.scan_max_id <= 0x7FE:
            raise ValueError(f'rig_check.scan_max_id: 1 .. 2046, got {self.scan_max_id}')
        if self.can_bitrate <= 0:
            raise ValueError(f'rig_check.can_bitrate: must be > 0, got {self.can_bitrate}')
        self.model()  # ValueError naming the friction setting

    def model(self) -> PlantParams:
        """The plant the direction steps judge the rig against: the model's, with this
        friction."""
        values = {}
        for name in FRICTION:
            values[name] = tuple(float(v) for v in check_vector(
                f'rig_check.{name}', getattr(self, name), N_JOINTS))
            if min(values[name]) < 0.0:
                raise ValueError(f'rig_check.{name}: must be >= 0 per joint, got '
                                 f'{list(values[name])}')
        if any(s < c for s, c in zip(values['friction_static_nm'],
                                     values['friction_coulomb_nm'], strict=True)):
            raise ValueError('rig_check.friction_static_nm: must be >= friction_coulomb_nm '
                             'per joint (the break-away torque)')
        friction = FrictionParams(
            coulomb_nm=values['friction_coulomb_nm'], static_nm=values['friction_static_nm'],
            stribeck_velocity_rad_s=MODEL.friction.stribeck_velocity_rad_s,
            viscous_nm_s_rad=values['friction_viscous_nm_s_rad'])
        return dataclasses.replace(MODEL, friction=friction)


def add_parser(sub, name: str) -> None:
    """Register the subcommand."""
    p = sub.add_parser(name, help='commission a rig: wiring, directions, sensors',
                       description=__doc__.split('\n\n')[0])
    p.add_argument('action', choices=('check',))
    p.add_argument('--hardware', choices=('real', 'mock'), default='real',
                   help='real (the devices of --config, the default) or mock (mock_hardware, '
                        'started here)')
    p.add_argument('--config', default=str(config_path('rig.yaml')), help='the rig\'s config')
    p.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                   help='override one setting (rig_check.*, motor_driver.*, ft_sensor.*, '
                        'mock_hardware.*)')
    p.add_argument('--json', metavar='FILE', help='write the report (JSON) here')
    p.set_defaults(run=run)


# -- config ---------------------------------------------------------------------------------
def sections() -> dict:
    """The names a rig config may use: every node's declarations plus rig_check's fields."""
    from .interfaces import declared
    return {**declared(), 'rig_check': {f.name: {} for f in
                                        dataclasses.fields(RigCheckParams)}}


def load(args) -> dict:
    """{section: {param: value}}: the config file, the --set overrides, each checked."""
    from .bringup_plan import apply_overrides, load_config
    names = sections()
    config = load_config(args.config, names)
    apply_overrides(config, args.set, names)
    return config


def with_defaults(config: dict, node: str) -> dict:
    """A node's parameters: its declared defaults, then the config's."""
    from .interfaces import declared
    return {**{k: v['default'] for k, v in declared()[node].items()}, **config.get(node, {})}


def rig_params(config: dict) -> RigCheckParams:
    values = dict(config.get('rig_check', {}))
    for name in ('posture_rad', *FRICTION):
        if name in values:
            values[name] = tuple(values[name])
    return RigCheckParams(**values)


# -- the mock -------------------------------------------------------------------------------
def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def mock_setup(config: dict, rig: RigCheckParams) -> tuple[dict, dict]:
    """(mock_hardware's parameters, the config pointed at it): the mock wired as the config
    describes, standing at the posture, on free ports of 127.0.0.1."""
    driver = with_defaults(config, 'motor_driver')
    ft = with_defaults(config, 'ft_sensor')
    can_port = free_port(socket.SOCK_STREAM)
    ports = {name: free_port(socket.SOCK_DGRAM) for name in ft['sensors']}
    mock = {'can_interface': 'socketcand', 'can_channel': driver['can_channel'],
            'socketcand_port': can_port, 'scenario': 'detached', 'q0_rad': list(rig.posture_rad),
            'ft_rate_hz': float(rig.sensor_rate_hz), 'sensors': list(ft['sensors']),
            **{k: list(driver[k]) for k in ('motor_ids', 'direction', 'zero_offset_rad',
                                            'transmission_ratio')},
            **{f'{name}.port': port for name, port in ports.items()}}
    mock.update(config.get('mock_hardware', {}))
    pointed = {**config, 'motor_driver': {**config.get('motor_driver', {}),
                                          'can_interface': 'socketcand',
                                          'socketcand_host': '127.0.0.1',
                                          'socketcand_port': mock['socketcand_port']},
               'ft_sensor': {**config.get('ft_sensor', {}),
                             **{f'{n}.address': '127.0.0.1' for n in ft['sensors']},
                             **{f'{n}.port': mock[f'{n}.port'] for n in ft['sensors']}}}
    return mock, pointed


def start_mock(params: dict, log_dir: Path) -> subprocess.Popen:
    """mock_hardware in a process of its own (host-local DDS, a domain of its own unless
    ROS_DOMAIN_ID is set); returns once its socketcand port accepts."""
    import yaml

    from ..nodes.dds_scope import host_local_env
    from .bringup_plan import PRIVATE_DOMAINS
    path = log_dir / 'mock_hardware.yaml'
    path.write_text(yaml.safe_dump({'mock_hardware': {'ros__parameters': params}}))
    env = dict(os.environ)
    env.setdefault('ROS_DOMAIN_ID', str(PRIVATE_DOMAINS[0] + os.getpid() %
                                        (PRIVATE_DOMAINS[1] - PRIVATE_DOMAINS[0])))
    host_local_env(env)
    log = open(log_dir / 'mock_hardware.log', 'w')  # noqa: SIM115 - the process's lifetime
    proc = subprocess.Popen([sys.executable, '-m', 'exo_teleop.nodes.mock_hardware',
                             '--ros-args', '--params-file', str(path)],
                            stdout=log, stderr=subprocess.STDOUT, env=env)
    end = time.monotonic() + MOCK_READY_S
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise ValueError(f'mock_hardware exited with {proc.returncode}: '
                             f'{(log_dir / "mock_hardware.log").read_text()[-800:]}')
        try:
            socket.create_connection(('127.0.0.1', params['socketcand_port']), 0.2).close()
            return proc
        except OSError:
            time.sleep(0.1)
    stop_mock(proc)
    raise ValueError(f'mock_hardware did not listen on 127.0.0.1:{params["socketcand_port"]} '
                     f'in {MOCK_READY_S:g} s')


def stop_mock(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


# -- the check ------------------------------------------------------------------------------
def open_chain(driver: dict):
    """(MitMotorChain, the CAN interface's step)."""
    from ..devices.can_bus import open_bus
    from ..devices.errors import DeviceConfigError
    from ..devices.motors import MitMotorChain
    from ..nodes.common import ParameterError
    from ..nodes.driver_params import check_driver_parameters
    try:
        configs, _ = check_driver_parameters(driver)
    except ParameterError as err:
        raise ValueError(f'motor_driver.{err}') from None
    channels = sorted({c.channel for c in configs})
    host, port = driver['socketcand_host'], int(driver['socketcand_port'])
    buses = {}
    try:
        for ch in channels:
            buses[ch] = open_bus(driver['can_interface'], ch, host, port)
    except DeviceConfigError as err:
        for bus in buses.values():
            bus.shutdown()
        return None, configs, steps.check_socketcand(host, port, channels[0], False, str(err))
    step = steps.check_socketcand(host, port, ', '.join(channels), True, '') \
        if driver['can_interface'] != 'socketcan' else None
    return MitMotorChain(configs, buses), configs, step


def check_motors(driver: dict, rig: RigCheckParams) -> list[steps.Step]:
    """CAN, ids, replies, zero, directions, gravity hold: the motor steps, in order."""
    from ..core.model import ExoModel
    out = []
    if driver['can_interface'] == 'socketcan':
        channels = sorted({ch or driver['can_channel'] for ch in driver['motor_channels']})
        out += [steps.check_socketcan(ch, rig.can_bitrate) for ch in channels]
        if any(s.status == 'fail' for s in out):
            return out + skipped(AFTER_CAN, 'the CAN interface')
    chain, configs, link = open_chain(driver)
    if link is not None:
        out.append(link)
    if chain is None:
        return out + skipped(AFTER_CAN, 'the CAN interface')
    with chain:
        scanned = list(range(1, rig.scan_max_id + 1))
        scanned += [c.motor_id for c in configs if c.motor_id not in scanned]
        answered = {}
        for bus in chain.buses.values():
            answered.update(steps.scan_ids(bus, scanned, configs[0].ranges))
        out.append(steps.check_ids(configs, answered, scanned))
        if out[-1].status == 'fail':
            return out + skipped(AFTER_CAN[1:], 'every motor answering')
        out.append(steps.check_replies(configs, answered))
        mover = steps.Mover(chain, float(driver['torque_limit_nm']), rig.max_velocity_rad_s)
        posture = np.asarray(rig.posture_rad, dtype=float)
        out.append(steps.check_zero(mover.read(), posture, rig.posture_tolerance_rad))
        pulse = PulseParams(min(rig.pulse_torque_nm, float(driver['torque_limit_nm'])),
                            rig.pulse_s, rig.rest_s)
        zero = np.asarray(driver['zero_offset_rad'], dtype=float)
        ids = [c.motor_id for c in configs]
        for joint in range(N_JOINTS):
            out.append(steps.check_direction(mover, joint, zero, pulse, ids, rig.model()))
            mover.too_fast = ''
        hold = steps.Mover(chain, min(rig.hold_torque_nm, float(driver['torque_limit_nm'])),
                           rig.max_velocity_rad_s / 4.0)
        out.append(steps.check_gravity_hold(hold, ExoModel().state(), rig.hold_s,
                                            rig.drift_limit_rad))
    return out


def skipped(names, needs: str) -> list[steps.Step]:
    return [steps.Step(name, 'skip', f'needs {needs}') for name in names]


def check_sensors(ft: dict, rig: RigCheckParams) -> list[steps.Step]:
    return [steps.check_sensor(name, (ft[f'{name}.address'], int(ft[f'{name}.port'])),
                               float(ft[f'{name}.counts_per_force']),
                               float(ft[f'{name}.counts_per_torque']), rig.sensor_rate_hz,
                               rig.bias_force_n) for name in ft['sensors']]


def run(args) -> int:
    config = load(args)
    rig = rig_params(config)
    meta = {'hardware': args.hardware, 'config': args.config, 'set': args.set,
            'posture_rad': list(rig.posture_rad)}
    mock = None
    with tempfile.TemporaryDirectory(prefix='exo_rig_') as tmp:
        if args.hardware == 'mock':
            params, config = mock_setup(config, rig)
            meta['mock_hardware'] = params
            mock = start_mock(params, Path(tmp))
        elif config.get('motor_driver', {}).get('can_interface', 'socketcan') != 'socketcan':
            raise ValueError(f'--hardware real: --config {args.config} has motor_driver.'
                             'can_interface other than socketcan; use --hardware mock')
        try:
            driver, ft = with_defaults(config, 'motor_driver'), with_defaults(config, 'ft_sensor')
            print(f'rig check ({args.hardware}): motors {list(driver["motor_ids"])} on '
                  f'{driver["can_interface"]} {driver["can_channel"]}, sensors '
                  + ', '.join(f'{n} {ft[f"{n}.address"]}:{ft[f"{n}.port"]}'
                              for n in ft['sensors']) + f'; posture {list(rig.posture_rad)} rad')
            found = check_motors(driver, rig)  # the sensors before the gravity hold
            hold = [s for s in found if s.step == 'gravity hold']
            found = [s for s in found if s.step != 'gravity hold'] + check_sensors(ft, rig) + hold
        finally:
            if mock is not None:
                stop_mock(mock)
    for step in found:
        print(step.line())
    result = steps.report(found, meta)
    failed = result['failed']
    print(f'rig check: {"FAIL" if failed else "PASS"}: {len(found) - len(failed)} of '
          f'{len(found)} steps passed' + (f'; failed: {", ".join(failed)}' if failed else ''))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + '\n')
    return 1 if failed else 0
