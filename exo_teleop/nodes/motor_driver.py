"""`motor_driver`: MIT-mode CAN motors <-> /exo/joint_states and /exo/command.

Every cycle (rate_hz): read the replies that arrived, publish /exo/joint_states (position,
velocity, effort = measured joint torque; stamp = reply time), decide the torque, send one
torque-mode frame per motor.

Always enforced, whatever arrives on /exo/command: torque limit, speed limit, joint limits
(core.safety). Watchdog: a command is applied only while it arrived within command_timeout_s
and the joint state it answers (its stamp) is at most command_timeout_s old, else zero torque
and a WARN (core.safety.command_fresh); one stamped more than command_timeout_s from now is
rejected on arrival (commands_stale).
Fault, while enabled (a motor silent for silent_timeout_s = 20 ms of the driver's own on-schedule
time, or a reply error
code) -> zero torque to every motor and ERROR on /diagnostics until `~/enable` is called.
`~/enable` is refused unless every motor answered within the last 100 ms.
"""

import collections
import contextlib
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ..core.safety import (
    MotorImpedance,
    ReplyAges,
    SafetyParams,
    SilenceDetector,
    TorqueSafety,
    command_fresh,
)
from ..core.stats import percentiles
from ..core.tables import JOINT_NAMES, JointLimits, default_limits
from ..devices import mit
from ..devices.can_bus import INTERFACES, open_bus
from ..devices.errors import DeviceConfigError, DeviceIOError
from ..devices.motors import MitMotorChain, MotorConfig
from ..realtime import promote_dds_threads, try_promote_thread
from .common import ParameterError, accept, declare, joint_vector, reject, run_node
from .intra import TopicNode, active_hub

SILENT_TIMEOUT_S = 0.02  # about a motor firmware's own CAN timeout
ON_SCHEDULE_PERIODS = 1.5  # a check credits at most this, or 1/4 of silent_timeout_s
BUS_LOCK_TIMEOUT_S = 1.0  # services give up (and say so) rather than block the executor
BUS_BUSY = 'CAN bus busy: a send is blocked'
ENABLE_REPLY_AGE_S = 0.1  # ~/enable needs a reply from every motor this recent (on schedule)
CAN_BITRATE = 1_000_000
BUS_LOAD_WARN = 0.8
RUNTIME_PARAMETERS = ('command_timeout_s', 'torque_limit_nm', 'velocity_limit_rad_s')
LATENCY_KEEP = 20000  # command latencies kept between two diagnostics


def declare_driver_parameters(node) -> dict:
    """Declare every parameter of DESIGN section 9 (+ joint limits); return their values."""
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
                                   'joint torque limit, always enforced [N m]',
                                   min_value=1e-6, max_value=1000.0),
        'velocity_limit_rad_s': declare(node, 'velocity_limit_rad_s',
                                        limits.velocity_limit_rad_s,
                                        'joint speed limit, always enforced [rad/s]',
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
        limits = JointLimits(q_min_rad=list(p['q_min_rad']), q_max_rad=list(p['q_max_rad']),
                             q_home_rad=default_limits().q_home_rad,
                             velocity_limit_rad_s=p['velocity_limit_rad_s'],
                             torque_limit_nm=p['torque_limit_nm'])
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


class MotorDriver(TopicNode):
    """The motor driver node (see module docstring)."""

    NAME = 'motor_driver'
    EXECUTOR = 'single'  # device threads: the stock executor (docs/node-graph.md, "Executors")

    def __init__(self, **kwargs):
        super().__init__(self.NAME, **kwargs)
        self._bus_lock = threading.Lock()  # one frame exchange, or a limit change, at a time
        self.p = declare_driver_parameters(self)
        self.configs, limits = check_driver_parameters(self.p)
        # run-time changes may lower these, never raise them above their value at start
        self.start_limits = {name: self.p[name]
                             for name in ('torque_limit_nm', 'velocity_limit_rad_s')}
        self.start_joint_limits = {'q_min_rad': list(self.p['q_min_rad']),
                                   'q_max_rad': list(self.p['q_max_rad'])}
        self._set_safety(limits)
        channels = sorted({c.channel for c in self.configs})
        try:
            buses = {ch: open_bus(self.p['can_interface'], ch, self.p['socketcand_host'],
                                  self.p['socketcand_port']) for ch in channels}
        except DeviceConfigError as err:
            raise ParameterError(str(err)) from err
        wall = self.p['can_interface'] != 'virtual' and not self.get_parameter(
            'use_sim_time').value
        self.chain = MitMotorChain(self.configs, buses, clock=self.now_s,
                                   frame_timestamps=wall)
        self.period_s = 1.0 / self.p['rate_hz']
        self.enabled = False
        self.fault = ''  # reason, empty when healthy
        self.bus_errors = 0  # sends and reads the CAN transport refused
        self.stale = True
        self.command = None  # joint torques [N m]
        self.command_position = None  # q_des of the firmware gains [rad]; None = none
        self.command_velocity = None  # v_des of the firmware gains [rad/s]
        self.command_time = 0.0  # arrival [s]
        self.command_stamp_s = 0.0  # the joint state it answers [s]; 0 = unstamped
        self.commands_rejected = 0
        self.commands_stale = 0  # stamped with a joint state older than command_timeout_s
        self.max_gap_s = 0.0  # the longest time between two cycles of its own thread
        self.window_gap_s = 0.0  # the same since the last diagnostics
        self.scheduling, self.scheduling_errors = 'normal', []
        self.commands_received = 0
        self._commands_seen = 0  # commands_received at the previous cycle
        self.cycles_no_new_command = 0  # enabled cycles with no command since the last one
        self.silence = SilenceDetector(len(self.configs), self.period_s,
                                       self.p['silent_timeout_s'], ON_SCHEDULE_PERIODS)
        # the newest reply's age per motor over on-schedule time, as `silence`: a driver the
        # host stalled has not lost its motors (~/enable and the 'not answering' diagnostic)
        self.reply_ages = ReplyAges(len(self.configs), self.period_s, ENABLE_REPLY_AGE_S,
                                    ON_SCHEDULE_PERIODS)
        self._ages_lock = threading.Lock()  # the loop hears, services and diagnostics check
        self._last_state_stamp = 0.0
        self._last_cycle_s = self.now_s()
        self.state_age_s = None  # at the last send: now - the newest reply [s]
        self.states_published = 0
        # joint-state stamp -> command arrival [s]: the controller answers each state sample
        self.command_latency_s = collections.deque(maxlen=LATENCY_KEEP)
        self.latency_log = [] if self.p['latency_log'] else None
        self.cycles = 0
        self.stale_cycles = 0
        self.last_torque = [0.0] * len(self.configs)
        self._diag_t0, self._diag_cycles = time.monotonic(), 0
        self._load_t0 = time.monotonic()  # bus load and rates: wall time, whatever the clock
        self._load_frames = {ch: 0 for ch in buses}
        self.state_pub = self.create_publisher(JointState, '/exo/joint_states', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(JointState, '/exo/command', self._on_command, 10)
        self.create_service(Trigger, '~/enable', self._on_enable)
        self.create_service(Trigger, '~/disable', self._on_disable)
        self.create_service(Trigger, '~/zero', self._on_zero)
        self.add_on_set_parameters_callback(self._on_parameters)
        # Alone, the CAN loop runs in its own thread, paced to absolute deadlines (an rclpy
        # timer in the stock executor reached ~575 Hz here with the mock and sensors on the
        # same cores). Composed under a real-time loop, that loop calls read_stage and
        # write_stage instead. Services stay in the executor; the bus lock orders their frames
        # against the loop's.
        self._stop = threading.Event()
        self._loop_thread = None
        hub = active_hub()
        if hub is not None and hub.loop is not None:
            hub.loop.add_stage('read', self.read_stage, order=20)
            hub.loop.add_stage('write', self.write_stage, order=20)
            hub.loop.state_age = lambda: self.state_age_s
            hub.loop.fault_hooks.append(self.emergency_stop)
        else:
            self._loop_thread = threading.Thread(target=self._run_loop,
                                                 name='motor-driver-loop', daemon=True)
            self._loop_thread.start()
        self.diag_timer = self.create_timer(0.5, self._publish_diagnostics)
        self.get_logger().info(
            f'{len(self.configs)} motors on {self.p["can_interface"]} {channels}, '
            f'{self.p["rate_hz"]:g} Hz, limits {self.p["torque_limit_nm"]:g} N m '
            f'{self.p["velocity_limit_rad_s"]:g} rad/s; disabled until ~/enable')


    def _set_safety(self, limits: JointLimits) -> None:
        self.limits = limits
        self.safety = TorqueSafety(SafetyParams(limits=limits))
        old = getattr(self, 'impedance', None)
        self.impedance = MotorImpedance(self.p['stiffness_nm_rad'], self.p['damping_nm_s_rad'],
                                        limits, self.p['impedance_ramp_s'])
        if old is not None:  # a gain change at run time keeps the fade where it was
            self.impedance.scale, self.impedance.q_des = old.scale, old.q_des
            self.impedance.v_des = old.v_des

    def close(self) -> None:
        """Stop the loop, zero torque and exit motor mode, then release the buses."""
        self._stop.set()
        if self._loop_thread is not None:
            self._loop_thread.join(timeout=1.0)
        if self.latency_log is not None:
            import numpy as np
            np.save(self.p['latency_log'], np.asarray(self.latency_log))
        try:
            self.chain.send_torques([0.0] * len(self.configs))
            self.chain.send_special(mit.EXIT_MOTOR_MODE)
        except Exception:  # noqa: BLE001 - best effort on the way out
            pass
        self.chain.close()

    # -- inputs -------------------------------------------------------------------------
    def _on_command(self, msg: JointState) -> None:
        try:
            command = joint_vector(msg, 'effort')
            position = joint_vector(msg, 'position') if len(msg.position) else None
            velocity = (joint_vector(msg, 'velocity') if len(msg.velocity)
                        else [0.0] * len(command))
        except ValueError as err:
            self.commands_rejected += 1
            self.get_logger().warn(f'/exo/command rejected: {err}', throttle_duration_sec=1.0)
            return
        now = self.now_s()
        stamp_s = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        latency = now - stamp_s
        if stamp_s > 0.0 and abs(latency) > self.p['command_timeout_s']:
            # it answers a state older than the watchdog allows (a backlog delivered late,
            # a stalled controller) or its clock is not ours: never applied, however late
            self.commands_stale += 1
            self.get_logger().warn(
                f'/exo/command rejected: its stamp is {latency * 1e3:.0f} ms from now '
                f'(command_timeout_s {self.p["command_timeout_s"] * 1e3:.0f} ms)',
                throttle_duration_sec=1.0)
            return
        self.command = command
        self.command_position, self.command_velocity = position, velocity
        self.command_time, self.command_stamp_s = now, stamp_s
        self.commands_received += 1
        if stamp_s > 0.0:  # stamped with a joint-state stamp (0 = unstamped, by hand)
            self.command_latency_s.append(latency)
            if self.latency_log is not None:
                self.latency_log.append(latency)

    def _on_parameters(self, params):
        changes = {p.name: p.value for p in params}
        candidate = dict(self.p, **changes)
        for name, value in changes.items():
            if name in RUNTIME_PARAMETERS and not (isinstance(value, float) and value > 0.0):
                return reject(f'{name}: must be a float > 0, got {value!r}')
            start = self.start_limits.get(name)
            if start is not None and value > start:
                return reject(f'{name}: {value:g} is above its value at start ({start:g}); '
                              'limits can only be tightened at run time (a higher limit '
                              'needs a restart with a new parameter file)')
            if name in self.start_joint_limits and (reason := self._joint_limit_refusal(
                    name, value)):
                return reject(reason)
        try:
            check_gains(candidate)
        except ParameterError as err:
            return reject(str(err))
        try:
            limits = JointLimits(q_min_rad=list(candidate['q_min_rad']),
                                 q_max_rad=list(candidate['q_max_rad']),
                                 q_home_rad=self.limits.q_home_rad,
                                 velocity_limit_rad_s=candidate['velocity_limit_rad_s'],
                                 torque_limit_nm=candidate['torque_limit_nm'])
        except ValueError as err:
            return reject(str(err))
        with self._bus_lock:  # the next frame sent uses the new limits
            self.p = candidate
            self._set_safety(limits)
        return accept()

    def _joint_limit_refusal(self, name: str, value) -> str:
        """'' if `value` tightens (or keeps) the joint range at start, else why not."""
        start = self.start_joint_limits[name]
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

    # -- services -----------------------------------------------------------------------
    @contextlib.contextmanager
    def _bus(self):
        """The bus lock for a service, waiting at most BUS_LOCK_TIMEOUT_S; yields whether it
        was taken (services answer 'busy' rather than block the executor)."""
        free = self._bus_lock.acquire(timeout=BUS_LOCK_TIMEOUT_S)
        try:
            yield free
        finally:
            if free:
                self._bus_lock.release()

    def _reply_age_s(self, i: int) -> float:
        """Motor i's newest reply age [s] over the driver's on-schedule time (inf: never)."""
        with self._ages_lock:
            return self.reply_ages.age_s(i, self.now_s())

    def _note_replies(self) -> None:
        """After a poll: a motor with a newer reply is heard, the others age."""
        with self._ages_lock:
            self.reply_ages.note(self.now_s(), [st.reply_time_s for st in self.chain.states])

    def enable(self) -> tuple[bool, str]:
        """What ~/enable does (every motor into motor mode, faults cleared): (ok, message)."""
        return self._as_result(self._on_enable)

    def disable(self) -> tuple[bool, str]:
        """What ~/disable does (zero torque, motors out of motor mode): (ok, message)."""
        return self._as_result(self._on_disable)

    @staticmethod
    def _as_result(handler) -> tuple[bool, str]:
        from std_srvs.srv import Trigger
        response = handler(Trigger.Request(), Trigger.Response())
        return response.success, response.message

    def _on_enable(self, request, response):
        for i, cfg in enumerate(self.configs):
            if self._reply_age_s(i) > ENABLE_REPLY_AGE_S:
                response.success = False
                response.message = (f'motor {cfg.motor_id} ({cfg.joint}) has not answered in '
                                    f'the last {ENABLE_REPLY_AGE_S * 1e3:.0f} ms: not enabled')
                self.get_logger().error(response.message)
                return response
        with self._bus() as free:
            if not free:
                response.success, response.message = False, BUS_BUSY
                return response
            self.fault = ''
            for st in self.chain.states:
                st.in_flight.clear()
                st.unanswered = 0
            self.silence.reset()
            if not self._sent(response, 'not enabled', self.chain.send_special,
                              mit.ENTER_MOTOR_MODE):
                return response
            self.enabled = True
        response.success, response.message = True, 'motors in motor mode'
        self.get_logger().info('enabled')
        return response

    def _on_disable(self, request, response):
        self.enabled = False  # the loop sends zero torque from its next cycle on, lock or not
        with self._bus() as free:
            if free and not (
                    self._sent(response, 'zero torque not sent', self.chain.send_torques,
                               [0.0] * len(self.configs))
                    and self._sent(response, 'exit frame not sent', self.chain.send_special,
                                   mit.EXIT_MOTOR_MODE)):
                return response
        response.success, response.message = True, 'motors out of motor mode'
        self.get_logger().info('disabled')
        return response

    def _sent(self, response, refusal: str, send, *args) -> bool:
        """send(*args) for a service; a failed bus faults (_bus_failed) and the response says
        `refusal` with the reason (success false)."""
        try:
            send(*args)
            return True
        except DeviceIOError as err:
            self._bus_failed(err)
            response.success, response.message = False, f'{err}: {refusal}'
            return False

    def _on_zero(self, request, response):
        if self.enabled:
            response.success, response.message = False, 'refused while enabled: disable first'
            return response
        with self._bus() as free:
            if not free:
                response.success, response.message = False, BUS_BUSY
                return response
            if not self._sent(response, 'zero not set', self.chain.send_special, mit.SET_ZERO):
                return response
        response.success = True
        response.message = 'zero set at the current position (motors pause ~1 s)'
        return response

    # -- the loop -----------------------------------------------------------------------
    def _check_faults(self) -> None:
        """Silence judged in time over on-schedule time (core.safety.SilenceDetector), and
        reply error codes."""
        owing = [st.unanswered > 0 for st in self.chain.states]
        for i in self.silence.update(self.now_s(), owing):
            if not self.fault:
                cfg = self.configs[i]
                self._set_fault(f'motor {cfg.motor_id} ({cfg.joint}) silent for '
                                f'{self.silence.silent_s[i] * 1e3:.0f} ms')
        for cfg, st in zip(self.configs, self.chain.states, strict=True):
            if st.error and not self.fault:
                self._set_fault(f'motor {cfg.motor_id} ({cfg.joint}) error {st.error}: '
                                f'{mit.ERROR_CODES.get(st.error, "unknown")}')

    def emergency_stop(self, reason: str) -> None:
        """Fault (latched until ~/enable) and send zero torque now."""
        if not self.fault:
            self._set_fault(reason)
        self.last_torque = [0.0] * len(self.configs)
        with self._bus_lock:
            try:
                self.chain.send_torques(self.last_torque)
            except DeviceIOError as err:
                self._bus_failed(err)

    def _bus_failed(self, err: DeviceIOError) -> None:
        """A bus refused a frame or a read: fault (zero torque from now on, latched until
        ~/enable), said once; every later failure only counts (`bus_errors`)."""
        self.bus_errors += 1
        if not self.fault:
            self._set_fault(str(err))

    def _set_fault(self, reason: str) -> None:
        self.fault = reason
        self.get_logger().error(f'FAULT: {reason}; all motors at zero torque until ~/enable')

    def _torque(self) -> list[float]:
        n = len(self.configs)
        if self.fault or not self.enabled:
            return [0.0] * n
        fresh = self.command is not None and command_fresh(
            self.now_s(), self.command_time, self.command_stamp_s, self.p['command_timeout_s'])
        if not fresh:
            if not self.stale:
                self.get_logger().warn(f'no fresh /exo/command for '
                                       f'{self.p["command_timeout_s"] * 1e3:.0f} ms: zero torque')
            self.stale = True
            self.stale_cycles += 1
            return [0.0] * n
        self.stale = False
        states = self.chain.states
        return self.safety.apply([s.q_rad for s in states], [s.qd_rad_s for s in states],
                                 self.command)

    def before_spin(self) -> None:
        """Alone in its process (run_node): the executor thread real-time too, one below the
        loop thread (they share the GIL; see mock_hardware.before_spin)."""
        if self.p['thread_priority'] > 1 and self._loop_thread is not None:
            try_promote_thread(self.p['thread_priority'] - 1, self.scheduling_errors)
            promote_dds_threads(self.p['thread_priority'] - 1, self.scheduling_errors)

    def _run_loop(self) -> None:
        """Alone: read + write every period until close(); after a stall, skip missed cycles."""
        self.scheduling = try_promote_thread(self.p['thread_priority'], self.scheduling_errors)
        deadline = last = time.monotonic()
        while not self._stop.is_set():
            start = time.monotonic()
            gap, last = start - last, start
            self.max_gap_s = max(self.max_gap_s, gap)
            self.window_gap_s = max(self.window_gap_s, gap)
            try:
                self._tick()
            except Exception:  # noqa: BLE001
                if not self.context.ok():
                    return  # shutting down: the publishers are gone
                raise
            deadline += self.period_s
            delay = deadline - time.monotonic()
            if delay > 0.0:
                time.sleep(delay)
            elif delay < -self.period_s:
                deadline = time.monotonic()  # overrun: do not try to catch up

    def _tick(self) -> None:
        self.read_stage()
        self.write_stage()

    def read_stage(self, t_s: float = 0.0, period_s: float = 0.0) -> None:
        """Drain the replies and publish the state they give (composed in the loop, that
        publish runs the chain through to this cycle's /exo/command).

        Replies to this cycle's frames are read at the next cycle, waiting at most
        reply_wait_s for any still missing (a late reply would otherwise leave this cycle
        without a new state): the published state is about one period old and its stamp says
        when it was measured.
        """
        with self._bus_lock:
            try:
                self.chain.poll(self.p['reply_wait_s'])
            except DeviceIOError as err:
                self._bus_failed(err)
            self._note_replies()
        self._publish_state()

    def write_stage(self, t_s: float = 0.0, period_s: float = 0.0) -> None:
        """Check faults, decide this cycle's torque and send one frame per motor."""
        with self._bus_lock:
            if self.enabled:
                self._check_faults()
                if self.commands_received == self._commands_seen:
                    self.cycles_no_new_command += 1
            self._commands_seen = self.commands_received
            self.last_torque = self._torque()
            try:
                self._send_cycle()
            except DeviceIOError as err:
                self._bus_failed(err)  # the next cycles send zero torque, in case it is back
            newest = max(s.reply_time_s for s in self.chain.states)
            self.state_age_s = self.now_s() - newest if newest else None
            self.cycles += 1

    def _send_cycle(self) -> None:
        """This cycle's frames: torque only, or torque + the firmware gains (MotorImpedance)."""
        impedance = self.impedance
        now = self.now_s()
        # the fade runs on elapsed time, at most two periods per cycle (no jump after a stall)
        dt = min(max(now - self._last_cycle_s, 0.0), 2.0 * self.period_s)
        self._last_cycle_s = now
        if self.stale or self.fault or not self.enabled or not impedance.configured:
            impedance.reset()
            self.chain.send_torques(self.last_torque)
            return
        states = self.chain.states
        kp, kd, q_des, v_des = impedance.step(
            self.command_position, self.command_velocity, [s.q_rad for s in states],
            [s.qd_rad_s for s in states], self.last_torque, dt)
        if any(kp) or any(kd):
            self.chain.send_commands(self.last_torque, q_des, v_des, kp, kd)
        else:
            self.chain.send_torques(self.last_torque)

    def _publish_state(self) -> None:
        states = self.chain.states
        newest = max(s.reply_time_s for s in states)
        if newest == 0.0 or newest == self._last_state_stamp:
            return  # nothing heard yet, or nothing new since the last state
        self._last_state_stamp = newest
        self.states_published += 1
        msg = JointState()
        msg.header.stamp = Time(nanoseconds=int(newest * 1e9)).to_msg()
        msg.name = [c.joint for c in self.configs]
        msg.position = [s.q_rad for s in states]
        msg.velocity = [s.qd_rad_s for s in states]
        msg.effort = [s.tau_nm for s in states]
        self.state_pub.publish(msg)

    # -- diagnostics ----------------------------------------------------------------------
    def bus_load(self) -> dict[str, float]:
        """Fraction of CAN_BITRATE used per channel since the last call (worst-case stuffing)."""
        now = time.monotonic()
        span = max(now - self._load_t0, 1e-6)
        frames = {ch: self.chain.frames_sent[ch] + self.chain.frames_received[ch]
                  for ch in self.chain.buses}
        load = {ch: (frames[ch] - self._load_frames[ch]) * mit.frame_bits(8) / span / CAN_BITRATE
                for ch in frames}
        self._load_t0, self._load_frames = now, frames
        return load

    def _publish_diagnostics(self) -> None:
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        for i, (cfg, st) in enumerate(zip(self.configs, self.chain.states, strict=True)):
            status = DiagnosticStatus(name=f'motor_driver: {cfg.joint}',
                                      hardware_id=f'can id {cfg.motor_id} on {cfg.channel}')
            if self.fault or st.error:
                status.level, status.message = DiagnosticStatus.ERROR, self.fault or 'error'
            elif self.enabled and self.stale:
                status.level, status.message = DiagnosticStatus.WARN, 'stale command: zero torque'
            elif self._reply_age_s(i) > ENABLE_REPLY_AGE_S:
                status.level, status.message = DiagnosticStatus.WARN, 'not answering'
            else:
                status.level = DiagnosticStatus.OK
                status.message = 'enabled' if self.enabled else 'disabled'
            status.values = [KeyValue(key=k, value=str(v)) for k, v in (
                ('temperature_c', st.temperature_c), ('error', st.error),
                ('error_text', mit.ERROR_CODES.get(st.error, 'unknown')),
                ('reply_latency_ms', f'{st.latency_s * 1e3:.3f}'),
                ('frames_lost', st.frames_lost), ('position_rad', f'{st.q_rad:.4f}'))]
            array.status.append(status)
        now = time.monotonic()
        rate_hz = (self.cycles - self._diag_cycles) / max(now - self._diag_t0, 1e-6)
        self._diag_cycles, self._diag_t0 = self.cycles, now
        window_gap_s, self.window_gap_s = self.window_gap_s, 0.0
        latencies = sorted(self.chain.latency_samples)
        self.chain.latency_samples.clear()
        command_latencies = sorted(self.command_latency_s)
        self.command_latency_s.clear()

        reply_ms = {k: f'{v:.3f}' for k, v in percentiles(latencies, 1e3).items()}
        command_ms = {k: f'{v:.3f}' for k, v in percentiles(command_latencies, 1e3).items()}
        loop = DiagnosticStatus(name='motor_driver: loop', hardware_id='motor_driver',
                                level=DiagnosticStatus.OK,
                                message=f'{rate_hz:.0f} Hz of {self.p["rate_hz"]:g}')
        loop.values = [KeyValue(key='loop_rate_hz', value=f'{rate_hz:.1f}'),
                       KeyValue(key='reply_latency_p50_ms', value=reply_ms['p50']),
                       KeyValue(key='reply_latency_p99_ms', value=reply_ms['p99']),
                       KeyValue(key='reply_latency_max_ms', value=reply_ms['max']),
                       KeyValue(key='thread_max_gap_ms', value=f'{self.max_gap_s * 1e3:.2f}'),
                       KeyValue(key='scheduling', value=self.scheduling if not
                                self.scheduling_errors else self.scheduling_errors[0]),
                       KeyValue(key='thread_window_max_gap_ms',
                                value=f'{window_gap_s * 1e3:.2f}'),
                       KeyValue(key='command_latency_p50_ms', value=command_ms['p50']),
                       KeyValue(key='command_latency_p99_ms', value=command_ms['p99']),
                       KeyValue(key='commands_received', value=str(self.commands_received)),
                       KeyValue(key='states_published', value=str(self.states_published)),
                       KeyValue(key='cycles_no_new_command',
                                value=str(self.cycles_no_new_command)),
                       KeyValue(key='frames_lost',
                                value=str(sum(st.frames_lost for st in self.chain.states))),
                       KeyValue(key='bus_errors', value=str(self.bus_errors))]
        array.status.append(loop)
        for ch, load in self.bus_load().items():
            status = DiagnosticStatus(name=f'motor_driver: bus {ch}', hardware_id=ch)
            status.level = DiagnosticStatus.WARN if load > BUS_LOAD_WARN else DiagnosticStatus.OK
            status.message = f'bus load {100 * load:.0f} % of 1 Mbit/s (worst-case stuffing)'
            status.values = [KeyValue(key='bus_load', value=f'{load:.3f}'),
                             KeyValue(key='malformed_frames',
                                      value=str(self.chain.malformed_frames)),
                             KeyValue(key='unknown_id_frames',
                                      value=str(self.chain.unknown_id_frames)),
                             KeyValue(key='send_errors',
                                      value=str(self.chain.send_errors[ch])),
                             KeyValue(key='commands_rejected', value=str(self.commands_rejected)),
                             KeyValue(key='commands_stale', value=str(self.commands_stale)),
                             KeyValue(key='stale_cycles', value=str(self.stale_cycles))]
            array.status.append(status)
        self.diag_pub.publish(array)


def main(args=None):
    """ros2 run exo_teleop motor_driver."""
    return run_node(MotorDriver, args)


if __name__ == '__main__':
    raise SystemExit(main())
