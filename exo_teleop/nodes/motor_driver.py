"""`motor_driver`: MIT-mode CAN motors <-> /exo/joint_states and /exo/command.

The node converts messages, checks parameters and serves ~/enable, ~/disable and ~/zero; the
driver's decisions are devices/driver.DriverCore's (limits, watchdog, faults, the firmware
gains' fade; its docstring states them). Every cycle (rate_hz): read the replies that
arrived, publish /exo/joint_states (position, velocity, effort = measured joint torque;
stamp = reply time), decide the torque, send one torque-mode frame per motor. Composed, the
real-time loop runs the cycle; alone, a RealTimeLoop of its own does (the same class).
"""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ..core.stats import percentiles
from ..devices import mit
from ..devices.can_bus import open_bus
from ..devices.driver import ENABLE_REPLY_AGE_S, DriverCore
from ..devices.errors import DeviceConfigError
from ..realtime import promote_process
from .broadcast import diagnostics_qos
from .common import ParameterError, accept, joint_vector, reject, run_node
from .driver_params import (
    JOINT_LIMITS,
    START_LIMITS,
    check_driver_parameters,
    check_gains,
    declare_driver_parameters,
    limits_of,
    runtime_refusal,
)
from .intra import TopicNode, active_hub
from .rt_loop import LoopParams, RealTimeLoop

BUS_LOAD_WARN = 0.8


def _core_field(name: str) -> property:
    return property(lambda self: getattr(self.core, name), doc=f'DriverCore.{name}')


class MotorDriver(TopicNode):
    """The motor driver node (see module docstring)."""

    NAME = 'motor_driver'
    EXECUTOR = 'single'  # device threads: the stock executor (docs/node-graph.md, "Executors")
    # the core's state, read by tools and tests as the node's
    chain, fault, enabled = _core_field('chain'), _core_field('fault'), _core_field('enabled')
    stale, cycles, safety = _core_field('stale'), _core_field('cycles'), _core_field('safety')
    limits, last_torque = _core_field('limits'), _core_field('last_torque')
    commands_received = _core_field('commands_received')
    commands_stale, bus_errors = _core_field('commands_stale'), _core_field('bus_errors')

    def __init__(self, **kwargs):
        super().__init__(self.NAME, **kwargs)
        self.p = declare_driver_parameters(self)
        self.configs, limits = check_driver_parameters(self.p)
        # run-time changes may tighten these, never widen them beyond their value at start
        self.start_limits = {name: self.p[name] for name in START_LIMITS}
        self.start_limits.update({name: list(self.p[name]) for name in JOINT_LIMITS})
        channels = sorted({c.channel for c in self.configs})
        try:
            buses = {ch: open_bus(self.p['can_interface'], ch, self.p['socketcand_host'],
                                  self.p['socketcand_port']) for ch in channels}
        except DeviceConfigError as err:
            raise ParameterError(str(err)) from err
        wall = self.p['can_interface'] != 'virtual' and not self.get_parameter(
            'use_sim_time').value
        self.core = DriverCore(self.configs, buses, limits, self.p, self.now_s,
                               self.get_logger(), frame_timestamps=wall)
        self.commands_rejected = 0  # not a JointState of the four joints
        self._diag_t0, self._diag_cycles = time.monotonic(), 0
        self.state_pub = self.create_publisher(JointState, '/exo/joint_states', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', diagnostics_qos())
        self.create_subscription(JointState, '/exo/command', self._on_command, 10)
        self.create_service(Trigger, '~/enable', self._on_enable)
        self.create_service(Trigger, '~/disable', self._on_disable)
        self.create_service(Trigger, '~/zero', self._on_zero)
        self.add_on_set_parameters_callback(self._on_parameters)
        self.loop = self._start_loop()
        self.diag_timer = self.create_timer(0.5, self._publish_diagnostics)
        self.get_logger().info(
            f'{len(self.configs)} motors on {self.p["can_interface"]} {channels}, '
            f'{self.p["rate_hz"]:g} Hz, limits {self.p["torque_limit_nm"]:g} N m '
            f'{self.p["velocity_limit_rad_s"]:g} rad/s; disabled until ~/enable')

    def _start_loop(self):
        """Composed: the real-time loop calls read_stage and write_stage (None is returned).
        Alone: a RealTimeLoop of its own, paced to absolute deadlines (an rclpy timer in the
        stock executor reached ~575 Hz with the mock and sensors on the same cores).
        Services stay in the executor; the core's bus lock orders their frames against the
        loop's."""
        hub = active_hub()
        loop = hub.loop if hub is not None else None
        own = loop is None
        if own:
            loop = RealTimeLoop(LoopParams(rate_hz=self.p['rate_hz'], freeze_gc=False,
                                           thread_priority=self.p['thread_priority']),
                                self.now_s, context_ok=self.context.ok,
                                log_error=lambda text: self.get_logger().error(text))
        loop.add_stage('read', self.read_stage, order=20)
        loop.add_stage('write', self.write_stage, order=20)
        loop.state_age = lambda: self.core.state_age_s
        loop.fault_hooks.append(self.emergency_stop)
        if not own:
            return None
        loop.start()
        return loop

    def close(self) -> None:
        """Stop the loop, zero torque and exit motor mode, then release the buses."""
        if self.loop is not None:
            self.loop.stop(timeout_s=1.0)
        if self.core.latency_log is not None:
            import numpy as np
            np.save(self.p['latency_log'], np.asarray(self.core.latency_log))
        self.core.close()

    def before_spin(self) -> None:
        """Alone in its process (run_node): the executor thread real-time too, one below the
        loop thread (they share the GIL; see mock_hardware.before_spin)."""
        if self.p['thread_priority'] > 1 and self.loop is not None:
            promote_process(self.p['thread_priority'] - 1, self.loop.errors)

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
        stamp_s = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        refusal = self.core.offer_command(command, position, velocity, stamp_s)
        if refusal:
            self.get_logger().warn(f'/exo/command rejected: {refusal}',
                                   throttle_duration_sec=1.0)

    def _on_parameters(self, params):
        changes = {p.name: p.value for p in params}
        refusal = runtime_refusal(changes, self.start_limits)
        if refusal:
            return reject(refusal)
        candidate = dict(self.p, **changes)
        try:
            check_gains(candidate)
            limits = limits_of(candidate, self.core.limits.q_home_rad)
        except (ParameterError, ValueError) as err:
            return reject(str(err))
        self.p = candidate
        self.core.set_limits(limits, candidate)  # the next frame sent uses them
        return accept()

    # -- services -----------------------------------------------------------------------
    def enable(self) -> tuple[bool, str]:
        """What ~/enable does (every motor into motor mode, faults cleared): (ok, message)."""
        return self.core.enable()

    def disable(self) -> tuple[bool, str]:
        """What ~/disable does (zero torque, motors out of motor mode): (ok, message)."""
        return self.core.disable()

    @staticmethod
    def _answer(response, result: tuple[bool, str]):
        response.success, response.message = result
        return response

    def _on_enable(self, request, response):
        return self._answer(response, self.core.enable())

    def _on_disable(self, request, response):
        return self._answer(response, self.core.disable())

    def _on_zero(self, request, response):
        return self._answer(response, self.core.zero())

    def emergency_stop(self, reason: str) -> None:
        """Fault (latched until ~/enable) and send zero torque now."""
        self.core.emergency_stop(reason)

    def _check_faults(self) -> None:
        self.core.check_faults()

    # -- the cycle ----------------------------------------------------------------------
    def read_stage(self, t_s: float = 0.0, period_s: float = 0.0) -> None:
        """Drain the replies and publish the state they give (composed in the loop, that
        publish runs the chain through to this cycle's /exo/command)."""
        state = self.core.read()
        if state is None:
            return
        stamp_s, q, qd, tau = state
        msg = JointState()
        msg.header.stamp = Time(nanoseconds=int(stamp_s * 1e9)).to_msg()
        msg.name = [c.joint for c in self.configs]
        msg.position, msg.velocity, msg.effort = q, qd, tau
        self.state_pub.publish(msg)

    def write_stage(self, t_s: float = 0.0, period_s: float = 0.0) -> None:
        """Check faults, decide this cycle's torque and send one frame per motor."""
        self.core.write()

    # -- diagnostics ----------------------------------------------------------------------
    def _thread_gaps(self) -> tuple[float, float]:
        """(longest, longest since the last call) time between two cycles of its own loop
        thread [s]; 0 composed (the real-time loop reports its own)."""
        if self.loop is None:
            return 0.0, 0.0
        window_s, self.loop.window_gap_s = self.loop.window_gap_s, 0.0
        return self.loop.max_gap_s, window_s

    @property
    def scheduling(self) -> str:
        return self.loop.scheduling if self.loop is not None else 'normal'

    @property
    def scheduling_errors(self) -> list:
        return self.loop.errors if self.loop is not None else []

    def _publish_diagnostics(self) -> None:
        core = self.core
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        for i, (cfg, st) in enumerate(zip(self.configs, core.chain.states, strict=True)):
            status = DiagnosticStatus(name=f'motor_driver: {cfg.joint}',
                                      hardware_id=f'can id {cfg.motor_id} on {cfg.channel}')
            if core.fault or st.error:
                status.level, status.message = DiagnosticStatus.ERROR, core.fault or 'error'
            elif core.enabled and core.stale:
                status.level, status.message = DiagnosticStatus.WARN, 'stale command: zero torque'
            elif core.reply_age_s(i) > ENABLE_REPLY_AGE_S:
                status.level, status.message = DiagnosticStatus.WARN, 'not answering'
            else:
                status.level = DiagnosticStatus.OK
                status.message = 'enabled' if core.enabled else 'disabled'
            status.values = [KeyValue(key=k, value=str(v)) for k, v in (
                ('temperature_c', st.temperature_c), ('error', st.error),
                ('error_text', mit.ERROR_CODES.get(st.error, 'unknown')),
                ('reply_latency_ms', f'{st.latency_s * 1e3:.3f}'),
                ('frames_lost', st.frames_lost), ('position_rad', f'{st.q_rad:.4f}'))]
            array.status.append(status)
        now = time.monotonic()
        rate_hz = (core.cycles - self._diag_cycles) / max(now - self._diag_t0, 1e-6)
        self._diag_cycles, self._diag_t0 = core.cycles, now
        max_gap_s, window_gap_s = self._thread_gaps()
        latencies, command_latencies = core.take_latencies()

        reply_ms = {k: f'{v:.3f}' for k, v in percentiles(latencies, 1e3).items()}
        command_ms = {k: f'{v:.3f}' for k, v in percentiles(command_latencies, 1e3).items()}
        loop = DiagnosticStatus(name='motor_driver: loop', hardware_id='motor_driver',
                                level=DiagnosticStatus.OK,
                                message=f'{rate_hz:.0f} Hz of {self.p["rate_hz"]:g}')
        loop.values = [KeyValue(key='loop_rate_hz', value=f'{rate_hz:.1f}'),
                       KeyValue(key='reply_latency_p50_ms', value=reply_ms['p50']),
                       KeyValue(key='reply_latency_p99_ms', value=reply_ms['p99']),
                       KeyValue(key='reply_latency_max_ms', value=reply_ms['max']),
                       KeyValue(key='thread_max_gap_ms', value=f'{max_gap_s * 1e3:.2f}'),
                       KeyValue(key='scheduling', value=self.scheduling if not
                                self.scheduling_errors else self.scheduling_errors[0]),
                       KeyValue(key='thread_window_max_gap_ms',
                                value=f'{window_gap_s * 1e3:.2f}'),
                       KeyValue(key='command_latency_p50_ms', value=command_ms['p50']),
                       KeyValue(key='command_latency_p99_ms', value=command_ms['p99']),
                       KeyValue(key='commands_received', value=str(core.commands_received)),
                       KeyValue(key='states_published', value=str(core.states_read)),
                       KeyValue(key='cycles_no_new_command',
                                value=str(core.cycles_no_new_command)),
                       KeyValue(key='frames_lost',
                                value=str(sum(st.frames_lost for st in core.chain.states))),
                       KeyValue(key='bus_errors', value=str(core.bus_errors))]
        array.status.append(loop)
        for ch, load in core.bus_load().items():
            status = DiagnosticStatus(name=f'motor_driver: bus {ch}', hardware_id=ch)
            status.level = DiagnosticStatus.WARN if load > BUS_LOAD_WARN else DiagnosticStatus.OK
            status.message = f'bus load {100 * load:.0f} % of 1 Mbit/s (worst-case stuffing)'
            status.values = [KeyValue(key='bus_load', value=f'{load:.3f}'),
                             KeyValue(key='malformed_frames',
                                      value=str(core.chain.malformed_frames)),
                             KeyValue(key='unknown_id_frames',
                                      value=str(core.chain.unknown_id_frames)),
                             KeyValue(key='send_errors',
                                      value=str(core.chain.send_errors[ch])),
                             KeyValue(key='commands_rejected', value=str(self.commands_rejected)),
                             KeyValue(key='commands_stale', value=str(core.commands_stale)),
                             KeyValue(key='stale_cycles', value=str(core.stale_cycles))]
            array.status.append(status)
        self.diag_pub.publish(array)


def main(args=None):
    """ros2 run exo_teleop motor_driver."""
    return run_node(MotorDriver, args)


if __name__ == '__main__':
    raise SystemExit(main())
