"""motor_driver's parameters: declared with their units and ranges, checked at start and on
change (names in every error). The run-time policy: `command_timeout_s` and the limits may
change while it runs, the limits only tightened (a wider one needs a restart)."""

from ..core.tables import JOINT_NAMES, JointLimits, default_limits
from ..devices import mit
from ..devices.can_bus import INTERFACES
from ..devices.errors import DeviceConfigError
from ..devices.motors import MotorConfig
from .common import ParameterError, declare

SILENT_TIMEOUT_S = 0.02  # about a motor firmware's own CAN timeout
RUNTIME_PARAMETERS = ('command_timeout_s', 'torque_limit_nm', 'velocity_limit_rad_s')
START_LIMITS = ('torque_limit_nm', 'velocity_limit_rad_s')
JOINT_LIMITS = ('q_min_rad', 'q_max_rad')


def declare_driver_parameters(node) -> dict:
    """Declare every parameter (motors, bus, loop, limits, gains); return their values."""
    limits = default_limits()
    n = len(JOINT_NAMES)
    p = {
        'joints': declare(node, 'joints', list(JOINT_NAMES), 'joint names, chain order',
                          read_only=True),
        'motor_ids': declare(node, 'motor_ids', [1, 2, 3, 4], 'CAN id per joint',
                             read_only=True),
        'can_interface': declare(node, 'can_interface', 'socketcan',
                                 f'python-can interface: {", ".join(INTERFACES)}',
                                 read_only=True),
        'can_channel': declare(node, 'can_channel', 'can0', 'CAN channel', read_only=True),
        'motor_channels': declare(node, 'motor_channels', [''] * n,
                                  'channel per motor; empty = can_channel', read_only=True),
        'socketcand_host': declare(node, 'socketcand_host', '127.0.0.1',
                                   'socketcand daemon host', read_only=True),
        'socketcand_port': declare(node, 'socketcand_port', 29536, 'socketcand daemon port',
                                   read_only=True, min_value=1, max_value=65535),
        'silent_timeout_s': declare(node, 'silent_timeout_s', SILENT_TIMEOUT_S,
                                    'a motor unanswered this long faults the chain, counted '
                                    'only over time the driver itself ran on schedule [s]',
                                    read_only=True, min_value=1e-4, max_value=10.0),
        'reply_wait_s': declare(node, 'reply_wait_s', 0.0003,
                                'each cycle, wait this long at most for the replies to the '
                                'previous frames still missing (0 = never wait) [s]',
                                read_only=True, min_value=0.0, max_value=0.01),
        'latency_log': declare(node, 'latency_log', '',
                               'write command latencies [s] (.npy) here at exit (benchmarks)',
                               read_only=True),
        'rate_hz': declare(node, 'rate_hz', 1000.0, 'command/state loop rate [Hz]',
                           read_only=True, min_value=1.0, max_value=5000.0),
        'command_timeout_s': declare(node, 'command_timeout_s', 0.02,
                                     'watchdog: zero torque without a fresh command [s]',
                                     min_value=1e-4, max_value=10.0),
        'torque_limit_nm': declare(node, 'torque_limit_nm', limits.torque_limit_nm,
                                   'joint torque limit, always enforced; only lowered at run '
                                   'time [N m]',
                                   min_value=1e-6, max_value=1000.0),
        'velocity_limit_rad_s': declare(node, 'velocity_limit_rad_s',
                                        limits.velocity_limit_rad_s,
                                        'joint speed limit, always enforced; only lowered at '
                                        'run time [rad/s]',
                                        min_value=1e-6, max_value=100.0),
        'stiffness_nm_rad': declare(node, 'stiffness_nm_rad', [0.0] * n,
                                    'per joint: stiffness run in the motor firmware (MIT kp) '
                                    'towards the command position; 0 = none [N m/rad]'),
        'damping_nm_s_rad': declare(node, 'damping_nm_s_rad', [0.0] * n,
                                    'per joint: damping run in the motor firmware (MIT kd) '
                                    'towards the command velocity; 0 = none [N m s/rad]'),
        'thread_priority': declare(node, 'thread_priority', 0,
                                   'SCHED_FIFO priority of its own loop thread (alone, not in '
                                   'the real-time loop); 0 = normal scheduling', read_only=True,
                                   min_value=0, max_value=99),
        'impedance_ramp_s': declare(node, 'impedance_ramp_s', 0.2,
                                    'firmware gains fade in / out over this [s]',
                                    read_only=True, min_value=0.0, max_value=10.0),
        'q_min_rad': declare(node, 'q_min_rad', limits.q_min_rad.tolist(),
                             'lower joint limits; only raised at run time [rad]'),
        'q_max_rad': declare(node, 'q_max_rad', limits.q_max_rad.tolist(),
                             'upper joint limits; only lowered at run time [rad]'),
    }
    defaults = mit.MotorRanges()
    for name, default, text in (
            ('p_max', defaults.p_max, 'position range +- [rad]'),
            ('v_max', defaults.v_max, 'velocity range +- [rad/s]'),
            ('t_max', defaults.t_max, 'torque range +- [N m]'),
            ('kp_max', defaults.kp_max, 'kp range max'),
            ('kd_max', defaults.kd_max, 'kd range max'),
            ('direction', 1, 'motor direction +1 / -1'),
            ('zero_offset_rad', 0.0, 'joint angle at motor zero [rad]'),
            ('transmission_ratio', 1.0, 'joint pulley / motor pulley')):
        value = [default] * n
        p[name] = declare(node, name, value, f'per motor: {text}', read_only=True)
    return p


def check_gains(p: dict) -> None:
    """ParameterError unless 0 <= firmware gain <= what its MIT field encodes at the joint."""
    for name, field in (('stiffness_nm_rad', 'kp_max'), ('damping_nm_s_rad', 'kd_max')):
        values, top, ratio = p[name], p[field], p['transmission_ratio']
        if len(values) != len(top):
            raise ParameterError(f'{name}: needs {len(top)} values, got {len(values)}')
        for i, (g, k, r) in enumerate(zip(values, top, ratio, strict=True)):
            if not 0.0 <= g <= k * r * r:
                raise ParameterError(f'{name}[{i}]: must be in [0, {field} ratio^2 = '
                                     f'{k * r * r:g}], got {g}')


def check_driver_parameters(p: dict) -> tuple[list[MotorConfig], JointLimits]:
    """Validate; raise ParameterError naming the parameter. Returns motor configs, limits."""
    n = len(p['joints'])
    if list(p['joints']) != list(JOINT_NAMES):
        raise ParameterError(f'joints: must be {list(JOINT_NAMES)} (chain order), got '
                             f'{list(p["joints"])}')
    if p['can_interface'] not in INTERFACES:
        raise ParameterError(f'can_interface: must be one of {INTERFACES}, got '
                             f'{p["can_interface"]!r}')
    for name in ('motor_ids', 'motor_channels', 'p_max', 'v_max', 't_max', 'kp_max', 'kd_max',
                 'direction', 'zero_offset_rad', 'transmission_ratio'):
        if len(p[name]) != n:
            raise ParameterError(f'{name}: needs {n} values (one per joint), got {len(p[name])}')
    check_gains(p)
    if len(set(p['motor_ids'])) != n:
        raise ParameterError(f'motor_ids: duplicate CAN id in {list(p["motor_ids"])}')
    for name in ('rate_hz', *RUNTIME_PARAMETERS):
        if not p[name] > 0.0:
            raise ParameterError(f'{name}: must be > 0, got {p[name]}')
    try:
        limits = limits_of(p, default_limits().q_home_rad)
        configs = [MotorConfig(
            joint=p['joints'][i], motor_id=int(p['motor_ids'][i]),
            channel=p['motor_channels'][i] or p['can_channel'],
            ranges=mit.MotorRanges(p['p_max'][i], p['v_max'][i], p['t_max'][i],
                                   p['kp_max'][i], p['kd_max'][i]),
            direction=int(p['direction'][i]), zero_offset_rad=p['zero_offset_rad'][i],
            transmission_ratio=p['transmission_ratio'][i]) for i in range(n)]
    except (DeviceConfigError, ValueError) as err:
        raise ParameterError(str(err)) from err
    return configs, limits


def limits_of(p: dict, q_home_rad) -> JointLimits:
    """The joint limits the values in `p` give (ValueError naming the field)."""
    return JointLimits(q_min_rad=list(p['q_min_rad']), q_max_rad=list(p['q_max_rad']),
                       q_home_rad=q_home_rad, velocity_limit_rad_s=p['velocity_limit_rad_s'],
                       torque_limit_nm=p['torque_limit_nm'])


def runtime_refusal(changes: dict, at_start: dict) -> str:
    """'' if the changes may apply to a running driver, else why not. `at_start`: the
    values of START_LIMITS and JOINT_LIMITS at start."""
    for name, value in changes.items():
        if name in RUNTIME_PARAMETERS and not (isinstance(value, float) and value > 0.0):
            return f'{name}: must be a float > 0, got {value!r}'
        if name in START_LIMITS and value > at_start[name]:
            return (f'{name}: {value:g} is above its value at start ({at_start[name]:g}); '
                    'limits can only be tightened at run time (a higher limit needs a '
                    'restart with a new parameter file)')
        if name in JOINT_LIMITS and (reason := joint_limit_refusal(name, value,
                                                                    at_start[name])):
            return reason
    return ''


def joint_limit_refusal(name: str, value, start: list) -> str:
    """'' if `value` tightens (or keeps) the joint range at start, else why not."""
    if not (isinstance(value, (list, tuple)) or hasattr(value, 'tolist')) or \
            len(value) != len(start):
        return f'{name}: needs {len(start)} values, got {value!r}'
    lower = name == 'q_min_rad'
    wider = [i for i, (v, s) in enumerate(zip(value, start, strict=True))
             if (v < s if lower else v > s)]
    if wider:
        return (f'{name}: joint {wider[0] + 1} {value[wider[0]]:g} rad widens its range '
                f'at start ({start[wider[0]]:g} rad); joint limits can only be tightened '
                'at run time (a wider range needs a restart with a new parameter file)')
    return ''
