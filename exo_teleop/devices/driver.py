"""The motor driver's core, without ROS: MIT-mode motors on their CAN buses, the limits, the
watchdog, faults and the firmware-impedance fade (nodes/motor_driver.py is its node).

Every cycle: `read()` drains the replies (the newest state, or None when nothing new came),
`write()` checks faults, decides the torque and sends one frame per motor.

- Always enforced, whatever the command: torque limit, speed limit, joint limits
  (core.safety.TorqueSafety).
- Watchdog: a command is applied only while it arrived within `command_timeout_s` and the
  joint state it answers (its stamp) is at most `command_timeout_s` old, else zero torque
  and a WARN (core.safety.command_fresh). One stamped more than `command_timeout_s` from now
  is refused on arrival (`commands_stale`).
- Fault, while enabled (a motor silent for `silent_timeout_s` of the driver's own
  on-schedule time, a reply error code, a bus that refuses a frame): zero torque to every
  motor, latched until `enable()`. `enable()` is refused unless every motor answered within
  the last ENABLE_REPLY_AGE_S.

Times are seconds of the caller's clock (`clock()`); joint quantities are in joint space
(rad, rad/s, N m), in `configs` order. One lock orders every frame exchange: the loop's
cycles, the services and a limit change.
"""

import collections
import contextlib
import threading
import time

from ..core.safety import (
    MotorImpedance,
    ReplyAges,
    SafetyParams,
    SilenceDetector,
    TorqueSafety,
    command_fresh,
)
from ..core.tables import JointLimits
from . import mit
from .errors import DeviceIOError
from .motors import MitMotorChain, MotorConfig

ON_SCHEDULE_PERIODS = 1.5  # a check credits at most this, or 1/4 of silent_timeout_s
BUS_LOCK_TIMEOUT_S = 1.0  # services give up (and say so) rather than block the executor
BUS_BUSY = 'CAN bus busy: a send is blocked'
ENABLE_REPLY_AGE_S = 0.1  # enable() needs a reply from every motor this recent (on schedule)
CAN_BITRATE = 1_000_000
LATENCY_KEEP = 20000  # command latencies kept between two takes


class DriverCore:
    """The driver's state and decisions (see the module docstring). `settings`: the node's
    parameter values by name (rate_hz, reply_wait_s, silent_timeout_s, command_timeout_s,
    stiffness_nm_rad, damping_nm_s_rad, impedance_ramp_s, latency_log); `log`: an object
    with info / warn / error(text)."""

    def __init__(self, configs: list[MotorConfig], buses: dict, limits: JointLimits,
                 settings: dict, clock, log, frame_timestamps: bool = False):
        self.configs, self.settings, self.now_s, self.log = configs, dict(settings), clock, log
        self.chain = MitMotorChain(configs, buses, clock=clock,
                                   frame_timestamps=frame_timestamps)
        self.bus_lock = threading.Lock()  # one frame exchange, or a limit change, at a time
        self.period_s = 1.0 / settings['rate_hz']
        n = len(configs)
        self.set_limits(limits)
        self.enabled = False
        self.fault = ''  # reason, empty when healthy
        self.bus_errors = 0  # sends and reads the CAN transport refused
        self.stale = True
        self.command = None  # joint torques [N m]
        self.command_position = None  # q_des of the firmware gains [rad]; None = none
        self.command_velocity = None  # v_des of the firmware gains [rad/s]
        self.command_time = 0.0  # arrival [s]
        self.command_stamp_s = 0.0  # the joint state it answers [s]; 0 = unstamped
        self.commands_received = self.commands_stale = 0
        self._commands_seen = 0  # commands_received at the previous cycle
        self.cycles_no_new_command = 0  # enabled cycles with no command since the last one
        self.silence = SilenceDetector(n, self.period_s, settings['silent_timeout_s'],
                                       ON_SCHEDULE_PERIODS)
        # the newest reply's age per motor over on-schedule time, as `silence`: a driver the
        # host stalled has not lost its motors (enable() and the 'not answering' diagnostic)
        self.reply_ages = ReplyAges(n, self.period_s, ENABLE_REPLY_AGE_S, ON_SCHEDULE_PERIODS)
        self._ages_lock = threading.Lock()  # the loop hears, services and diagnostics check
        self._last_state_stamp = 0.0
        self._last_cycle_s = clock()
        self.state_age_s = None  # at the last send: now - the newest reply [s]
        self.states_read = 0
        # joint-state stamp -> command arrival [s]: the controller answers each state sample
        self.command_latency_s = collections.deque(maxlen=LATENCY_KEEP)
        self.latency_log = [] if settings['latency_log'] else None
        self.cycles = self.stale_cycles = 0
        self.last_torque = [0.0] * n
        self._load_t0 = time.monotonic()  # bus load: wall time, whatever the clock
        self._load_frames = {ch: 0 for ch in buses}

    # -- settings ---------------------------------------------------------------------------
    def set_limits(self, limits: JointLimits, settings: dict | None = None) -> None:
        """New limits (and settings); a gain change at run time keeps the fade where it was.
        The next frame sent uses them."""
        with self.bus_lock:
            if settings is not None:
                self.settings = dict(settings)
            s = self.settings
            self.limits = limits
            self.safety = TorqueSafety(SafetyParams(limits=limits))
            old = getattr(self, 'impedance', None)
            self.impedance = MotorImpedance(s['stiffness_nm_rad'], s['damping_nm_s_rad'],
                                            limits, s['impedance_ramp_s'])
            if old is not None:
                self.impedance.scale, self.impedance.q_des = old.scale, old.q_des
                self.impedance.v_des = old.v_des

    # -- commands ---------------------------------------------------------------------------
    def offer_command(self, torque_nm, position_rad, velocity_rad_s, stamp_s: float) -> str:
        """A command for the joints; '' when taken, else why it was refused. `stamp_s`: the
        joint state it answers (0 = unstamped)."""
        now = self.now_s()
        latency = now - stamp_s
        timeout_s = self.settings['command_timeout_s']
        if stamp_s > 0.0 and abs(latency) > timeout_s:
            # it answers a state older than the watchdog allows (a backlog delivered late,
            # a stalled controller) or its clock is not ours: never applied, however late
            self.commands_stale += 1
            return (f'its stamp is {latency * 1e3:.0f} ms from now (command_timeout_s '
                    f'{timeout_s * 1e3:.0f} ms)')
        self.command = torque_nm
        self.command_position, self.command_velocity = position_rad, velocity_rad_s
        self.command_time, self.command_stamp_s = now, stamp_s
        self.commands_received += 1
        if stamp_s > 0.0:
            self.command_latency_s.append(latency)
            if self.latency_log is not None:
                self.latency_log.append(latency)
        return ''

    # -- services ---------------------------------------------------------------------------
    @contextlib.contextmanager
    def _bus(self):
        """The bus lock, waiting at most BUS_LOCK_TIMEOUT_S; yields whether it was taken."""
        free = self.bus_lock.acquire(timeout=BUS_LOCK_TIMEOUT_S)
        try:
            yield free
        finally:
            if free:
                self.bus_lock.release()

    def reply_age_s(self, i: int) -> float:
        """Motor i's newest reply age [s] over the driver's on-schedule time (inf: never)."""
        with self._ages_lock:
            return self.reply_ages.age_s(i, self.now_s())

    def enable(self) -> tuple[bool, str]:
        """Every motor into motor mode, faults cleared: (ok, message)."""
        for i, cfg in enumerate(self.configs):
            if self.reply_age_s(i) > ENABLE_REPLY_AGE_S:
                message = (f'motor {cfg.motor_id} ({cfg.joint}) has not answered in the last '
                           f'{ENABLE_REPLY_AGE_S * 1e3:.0f} ms: not enabled')
                self.log.error(message)
                return False, message
        with self._bus() as free:
            if not free:
                return False, BUS_BUSY
            self.fault = ''
            for st in self.chain.states:
                st.in_flight.clear()
                st.unanswered = 0
            self.silence.reset()
            refused = self._send('not enabled', self.chain.send_special, mit.ENTER_MOTOR_MODE)
            if refused:
                return False, refused
            self.enabled = True
        self.log.info('enabled')
        return True, 'motors in motor mode'

    def disable(self) -> tuple[bool, str]:
        """Zero torque, motors out of motor mode: (ok, message)."""
        self.enabled = False  # the loop sends zero torque from its next cycle on, lock or not
        with self._bus() as free:
            if free:
                refused = self._send('zero torque not sent', self.chain.send_torques,
                                     [0.0] * len(self.configs)) or \
                    self._send('exit frame not sent', self.chain.send_special,
                               mit.EXIT_MOTOR_MODE)
                if refused:
                    return False, refused
        self.log.info('disabled')
        return True, 'motors out of motor mode'

    def zero(self) -> tuple[bool, str]:
        """Each motor's zero at its current position (refused while enabled)."""
        if self.enabled:
            return False, 'refused while enabled: disable first'
        with self._bus() as free:
            if not free:
                return False, BUS_BUSY
            refused = self._send('zero not set', self.chain.send_special, mit.SET_ZERO)
            if refused:
                return False, refused
        return True, 'zero set at the current position (motors pause ~1 s)'

    def _send(self, refusal: str, send, *args) -> str:
        """send(*args) for a service: '' when sent; a failed bus faults (bus_failed) and the
        answer is the reason plus `refusal`."""
        try:
            send(*args)
            return ''
        except DeviceIOError as err:
            self.bus_failed(err)
            return f'{err}: {refusal}'

    # -- faults -----------------------------------------------------------------------------
    def check_faults(self) -> None:
        """Silence judged over on-schedule time (core.safety.SilenceDetector), and reply
        error codes."""
        owing = [st.unanswered > 0 for st in self.chain.states]
        for i in self.silence.update(self.now_s(), owing):
            if not self.fault:
                cfg = self.configs[i]
                self.set_fault(f'motor {cfg.motor_id} ({cfg.joint}) silent for '
                               f'{self.silence.silent_s[i] * 1e3:.0f} ms')
        for cfg, st in zip(self.configs, self.chain.states, strict=True):
            if st.error and not self.fault:
                self.set_fault(f'motor {cfg.motor_id} ({cfg.joint}) error {st.error}: '
                               f'{mit.ERROR_CODES.get(st.error, "unknown")}')

    def emergency_stop(self, reason: str) -> None:
        """Fault (latched until enable()) and send zero torque now."""
        if not self.fault:
            self.set_fault(reason)
        self.last_torque = [0.0] * len(self.configs)
        with self.bus_lock:
            try:
                self.chain.send_torques(self.last_torque)
            except DeviceIOError as err:
                self.bus_failed(err)

    def bus_failed(self, err: DeviceIOError) -> None:
        """A bus refused a frame or a read: fault (zero torque from now on, latched until
        enable()), said once; every later failure only counts (`bus_errors`)."""
        self.bus_errors += 1
        if not self.fault:
            self.set_fault(str(err))

    def set_fault(self, reason: str) -> None:
        self.fault = reason
        self.log.error(f'FAULT: {reason}; all motors at zero torque until ~/enable')

    # -- the cycle --------------------------------------------------------------------------
    def read(self):
        """Drain the replies: (stamp [s], q [rad], qd [rad/s], tau [N m]) of the newest
        state, or None when nothing new arrived since the last one.

        Replies to a cycle's frames are read at the next cycle, waiting at most reply_wait_s
        for any still missing: the state is about one period old and its stamp says when it
        was measured."""
        with self.bus_lock:
            try:
                self.chain.poll(self.settings['reply_wait_s'])
            except DeviceIOError as err:
                self.bus_failed(err)
            states = self.chain.states
            with self._ages_lock:
                self.reply_ages.note(self.now_s(), [st.reply_time_s for st in states])
        newest = max(s.reply_time_s for s in states)
        if newest == 0.0 or newest == self._last_state_stamp:
            return None  # nothing heard yet, or nothing new since the last state
        self._last_state_stamp = newest
        self.states_read += 1
        return (newest, [s.q_rad for s in states], [s.qd_rad_s for s in states],
                [s.tau_nm for s in states])

    def write(self) -> None:
        """Check faults, decide this cycle's torque and send one frame per motor."""
        with self.bus_lock:
            if self.enabled:
                self.check_faults()
                if self.commands_received == self._commands_seen:
                    self.cycles_no_new_command += 1
            self._commands_seen = self.commands_received
            self.last_torque = self.torque()
            try:
                self._send_cycle()
            except DeviceIOError as err:
                self.bus_failed(err)  # the next cycles send zero torque, in case it is back
            newest = max(s.reply_time_s for s in self.chain.states)
            self.state_age_s = self.now_s() - newest if newest else None
            self.cycles += 1

    def torque(self) -> list[float]:
        """This cycle's joint torques [N m]: the command within the limits, or zero."""
        n = len(self.configs)
        if self.fault or not self.enabled:
            return [0.0] * n
        timeout_s = self.settings['command_timeout_s']
        fresh = self.command is not None and command_fresh(
            self.now_s(), self.command_time, self.command_stamp_s, timeout_s)
        if not fresh:
            if not self.stale:
                self.log.warn(f'no fresh /exo/command for {timeout_s * 1e3:.0f} ms: '
                              'zero torque')
            self.stale = True
            self.stale_cycles += 1
            return [0.0] * n
        self.stale = False
        states = self.chain.states
        return self.safety.apply([s.q_rad for s in states], [s.qd_rad_s for s in states],
                                 self.command)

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

    # -- figures ----------------------------------------------------------------------------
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

    def take_latencies(self) -> tuple[list, list]:
        """(reply latencies, command latencies) [s] since the last take, sorted."""
        replies = sorted(self.chain.latency_samples)
        self.chain.latency_samples.clear()
        commands = sorted(self.command_latency_s)
        self.command_latency_s.clear()
        return replies, commands

    def close(self) -> None:
        """Zero torque and exit motor mode (best effort), then release the buses."""
        try:
            self.chain.send_torques([0.0] * len(self.configs))
            self.chain.send_special(mit.EXIT_MOTOR_MODE)
        except Exception:  # noqa: BLE001 - best effort on the way out
            pass
        self.chain.close()
