"""mock_hardware's parameters: the plant, the emulated motors and sensors, the human arm's
scenario and the faults it can inject, declared with their units and ranges and checked at
start (names in every error)."""

from ..core.tables import N_JOINTS, home_posture
from ..core.tables import SENSOR_FRAME_OF as SENSOR_FRAMES
from ..devices.datagram import TRANSPORTS
from ..devices.errors import DeviceConfigError
from ..devices.motors import MotorConfig
from .common import ParameterError, declare

SCENARIOS = ('idle', 'sinusoid', 'circle', 'random_smooth', 'detached')


def declare_mock_parameters(node) -> dict:
    """Declare every parameter of mock_hardware; return their values."""
    p = {
        'rate_hz': declare(node, 'rate_hz', 1000.0, 'plant step rate [Hz]', read_only=True,
                           min_value=10.0, max_value=5000.0),
        'can_interface': declare(node, 'can_interface', 'socketcand',
                                 'virtual (same process) or socketcand (TCP 127.0.0.1)',
                                 read_only=True),
        'can_channel': declare(node, 'can_channel', 'can0', 'CAN channel name',
                               read_only=True),
        'lockstep': declare(node, 'lockstep', False,
                            'stepped by the real-time loop (simulated time), no threads',
                            read_only=True),
        'rdt_transport': declare(node, 'rdt_transport', 'udp',
                                 f'RDT transport: {" | ".join(TRANSPORTS)}',
                                 read_only=True),
        'socketcand_port': declare(node, 'socketcand_port', 29536,
                                   'socketcand server port on 127.0.0.1 (0 = any)',
                                   read_only=True, min_value=0, max_value=65535),
        'motor_ids': declare(node, 'motor_ids', [1, 2, 3, 4], 'CAN id per joint',
                             read_only=True),
        'direction': declare(node, 'direction', [1] * N_JOINTS, 'per motor +1 / -1',
                             read_only=True),
        'zero_offset_rad': declare(node, 'zero_offset_rad', [0.0] * N_JOINTS,
                                   'per motor joint angle at motor zero', read_only=True),
        'transmission_ratio': declare(node, 'transmission_ratio', [1.0] * N_JOINTS,
                                      'per motor joint / motor pulley', read_only=True),
        'sensors': declare(node, 'sensors', ['elbow', 'hand'], 'emulated F/T sensors',
                           read_only=True),
        'ft_rate_hz': declare(node, 'ft_rate_hz', 1000.0, 'RDT stream rate [Hz]',
                              read_only=True, min_value=1.0, max_value=7000.0),
        'counts_per_force': declare(node, 'counts_per_force', 1e6, 'counts per N',
                                    read_only=True, min_value=1.0),
        'counts_per_torque': declare(node, 'counts_per_torque', 1e6, 'counts per N m',
                                     read_only=True, min_value=1.0),
        'scenario': declare(node, 'scenario', 'idle', f'human arm: {", ".join(SCENARIOS)}',
                            read_only=True),
        'seed': declare(node, 'seed', 0, 'seed of random_smooth', read_only=True),
        'truth_rate_hz': declare(node, 'truth_rate_hz', 100.0,
                                 'ground-truth publish rate [Hz]', read_only=True,
                                 min_value=1.0, max_value=1000.0),
        'thread_priority': declare(
            node, 'thread_priority', 60, 'SCHED_FIFO priority of the emulated devices\' '
            'threads (plant, CAN replies), as hardware is not preempted by the host; '
            '0 = normal scheduling', read_only=True, min_value=0, max_value=99),
        'motor_can_timeout_s': declare(
            node, 'motor_can_timeout_s', 0.1, 'emulated firmware CAN timeout: no command '
            'frame this long -> no torque (0 = off: a deaf motor) [s]', read_only=True,
            min_value=0.0, max_value=10.0),
        'fault_silent_motor': declare(node, 'fault_silent_motor', 0,
                                      'CAN id of a motor that stops answering (0 none)'),
        'fault_error_motor': declare(node, 'fault_error_motor', 0,
                                     'CAN id of a motor that reports fault_error_code'),
        'fault_error_code': declare(node, 'fault_error_code', 1,
                                    'error code 1..6 (see devices.mit.ERROR_CODES)',
                                    min_value=1, max_value=6),
        'fault_sensor_stall': declare(node, 'fault_sensor_stall', '',
                                      'sensor that stops sending (empty none)'),
        'fault_sensor_saturate': declare(node, 'fault_sensor_saturate', '',
                                         'sensor that reports saturation (empty none)'),
        'fault_garbage': declare(node, 'fault_garbage', False,
                                 'also send malformed frames and packets'),
        'q0_rad': declare(node, 'q0_rad', list(home_posture()),
                          'posture the plant starts in, at rest [rad]', read_only=True),
        # miswiring, for rig check: what a rig built wrong does
        'swap_motor_ids': declare(node, 'swap_motor_ids', [0, 0],
                                  'two CAN ids whose motors sit on each other\'s joints '
                                  '([0, 0] none)', read_only=True),
        'invert_motor': declare(node, 'invert_motor', [0],
                                'joints (1-4) whose motor is mounted the other way round: '
                                'torque and encoder reversed ([0] none)', read_only=True),
        'missing_sensor': declare(node, 'missing_sensor', '',
                                  'sensor that is not there: no RDT answer (empty none)',
                                  read_only=True),
        'friction_scale': declare(node, 'friction_scale', 1.0,
                                  'the joints\' Coulomb, static and viscous friction as a '
                                  'multiple of the model\'s (core/friction.py): a rig whose '
                                  'cables run easier or stiffer', read_only=True,
                                  min_value=0.0, max_value=10.0),
        'sensor_rate_hz': declare(node, 'sensor_rate_hz', [0.0],
                                  'RDT stream rate per sensor, in `sensors` order ([0.0]: '
                                  'every sensor at ft_rate_hz) [Hz]', read_only=True),
    }
    for i, name in enumerate(p['sensors']):
        p[f'{name}.port'] = declare(node, f'{name}.port', 49152 + i,
                                    f'UDP port of sensor {name} on 127.0.0.1',
                                    read_only=True, min_value=0, max_value=65535)
    return p

def check_mock_parameters(p: dict) -> None:
    """Validate; raise ParameterError naming the parameter."""
    if p['can_interface'] not in ('virtual', 'socketcand'):
        raise ParameterError(f'can_interface: the mock serves virtual or socketcand, got '
                             f'{p["can_interface"]!r}')
    if p['rdt_transport'] not in TRANSPORTS:
        raise ParameterError(f'rdt_transport: must be one of {TRANSPORTS}, got '
                             f'{p["rdt_transport"]!r}')
    if p['scenario'] not in SCENARIOS:
        raise ParameterError(f'scenario: must be one of {SCENARIOS}, got {p["scenario"]!r}')
    for name in ('motor_ids', 'direction', 'zero_offset_rad', 'transmission_ratio'):
        if len(p[name]) != N_JOINTS:
            raise ParameterError(f'{name}: needs {N_JOINTS} values, got {len(p[name])}')
    if len(set(p['motor_ids'])) != N_JOINTS:
        raise ParameterError(f'motor_ids: duplicate CAN id in {list(p["motor_ids"])}')
    unknown = set(p['sensors']) - set(SENSOR_FRAMES)
    if unknown:
        raise ParameterError(f'sensors: unknown {sorted(unknown)}; known '
                             f'{list(SENSOR_FRAMES)}')
    check_miswiring(p)
    try:
        for m, d, r in zip(p['motor_ids'], p['direction'], p['transmission_ratio'],
                           strict=True):
            MotorConfig(joint='x', motor_id=int(m), direction=int(d),
                        transmission_ratio=r)
    except DeviceConfigError as err:
        raise ParameterError(str(err)) from err


def check_miswiring(p: dict) -> None:
    """The miswiring parameters name ids, joints and sensors that exist."""
    swap = list(p['swap_motor_ids'])
    if swap != [0, 0] and (len(swap) != 2 or len(set(swap)) != 2
                           or not set(swap) <= set(p['motor_ids'])):
        raise ParameterError(f'swap_motor_ids: two different ids of motor_ids '
                             f'{list(p["motor_ids"])}, or [0, 0]; got {swap}')
    inverted = [j for j in p['invert_motor'] if j != 0]
    if any(not 1 <= j <= N_JOINTS for j in inverted):
        raise ParameterError(f'invert_motor: joints 1-{N_JOINTS} (or [0]), got '
                             f'{list(p["invert_motor"])}')
    if p['missing_sensor'] and p['missing_sensor'] not in p['sensors']:
        raise ParameterError(f'missing_sensor: one of sensors {list(p["sensors"])} or empty, '
                             f'got {p["missing_sensor"]!r}')
    rates = list(p['sensor_rate_hz'])
    if rates != [0.0] and (len(rates) != len(p['sensors'])
                           or not all(1.0 <= r <= 7000.0 for r in rates)):
        raise ParameterError(f'sensor_rate_hz: one rate in 1 .. 7000 Hz per sensor '
                             f'{list(p["sensors"])}, or [0.0]; got {rates}')
    if len(p['q0_rad']) != N_JOINTS:
        raise ParameterError(f'q0_rad: needs {N_JOINTS} values, got {len(p["q0_rad"])}')


def wired(p: dict) -> tuple[list[int], list[int]]:
    """(CAN id, direction) per joint as the mock's motors are actually mounted: motor_ids and
    direction with swap_motor_ids and invert_motor applied."""
    ids, directions = [int(m) for m in p['motor_ids']], [int(d) for d in p['direction']]
    a, b = (int(x) for x in p['swap_motor_ids'])
    if a:
        i, j = ids.index(a), ids.index(b)
        ids[i], ids[j] = b, a
    for joint in p['invert_motor']:
        if joint:
            directions[joint - 1] *= -1
    return ids, directions


def sensor_rates(p: dict) -> dict[str, float]:
    """{sensor: its RDT rate [Hz]}."""
    rates = list(p['sensor_rate_hz'])
    if rates == [0.0]:
        rates = [p['ft_rate_hz']] * len(p['sensors'])
    return dict(zip(p['sensors'], (float(r) for r in rates), strict=True))
