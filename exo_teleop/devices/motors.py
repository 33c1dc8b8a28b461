"""A chain of MIT-mode motors on one or more CAN buses, in joint units.

Joint side from motor side (per motor: direction d = +-1, transmission ratio n = joint pulley /
motor pulley, zero offset q0):  q = d p / n + q0,  q' = d v / n,  tau = d n t.
Commands are sent in torque mode (kp = kd = 0): t = d tau / n.
Replies are matched by data[0] (the motor id), whatever their arbitration id.
"""

import collections
import math
import time
from dataclasses import dataclass, field

import can

from . import mit
from .can_bus import send_all
from .errors import DeviceConfigError, DeviceIOError, MalformedFrameError

LOST_AFTER_S = 0.05  # a command unanswered this long is counted lost


TRACEBACK = 'Traceback (most recent call last)'


def _first_line(err: Exception) -> str:
    """The error in one line, without the traceback python-can's socketcand appends to its
    text (4.6: f'Failed to receive: {exc}  {traceback.format_exc()}', on the same line)."""
    text = str(err).strip()
    text = text.splitlines()[0].split(TRACEBACK)[0].rstrip() if text else ''
    return f'{type(err).__name__}: {text}' if text else repr(err)


@dataclass(frozen=True)
class MotorConfig:
    """One motor: joint name, CAN id, channel, field ranges, direction, offset, ratio."""

    joint: str
    motor_id: int
    channel: str = 'can0'
    ranges: mit.MotorRanges = field(default_factory=mit.MotorRanges)
    direction: int = 1
    zero_offset_rad: float = 0.0
    transmission_ratio: float = 1.0

    def __post_init__(self):
        if not 0 < self.motor_id < 0x7FF:
            raise DeviceConfigError(f'motor_ids: {self.motor_id} is not a standard CAN id 1..2046')
        if self.direction not in (1, -1):
            raise DeviceConfigError(f'direction: must be 1 or -1, got {self.direction}')
        if not (math.isfinite(self.transmission_ratio) and self.transmission_ratio > 0):
            raise DeviceConfigError(f'transmission_ratio: must be > 0, got '
                                    f'{self.transmission_ratio}')
        if not math.isfinite(self.zero_offset_rad):
            raise DeviceConfigError('zero_offset_rad: must be finite')


@dataclass
class MotorState:
    """Latest reply of one motor, in joint units, and its counters."""

    q_rad: float = 0.0
    qd_rad_s: float = 0.0
    tau_nm: float = 0.0
    temperature_c: int = 0
    error: int = 0
    motor_p_rad: float | None = None  # unwrapped motor-side position
    motor_p_raw: float = 0.0  # the last reported (wrapped) motor position
    reply_time_s: float = 0.0  # wall clock of the last reply
    latency_s: float = 0.0  # last reply time - send time of the command it answers
    in_flight: collections.deque = field(default_factory=collections.deque)  # send times
    frames_lost: int = 0  # commands unanswered after LOST_AFTER_S
    unanswered: int = 0  # commands sent since the last reply (the silence detector)


class MitMotorChain:
    """Send torque commands and special frames, collect replies, convert units.

    Use as a context manager (or call `close()`): the buses are shut down on exit.
    """

    def __init__(self, configs: list[MotorConfig], buses: dict[str, can.BusABC], *,
                 clock=time.time, frame_timestamps: bool = True):
        """clock() -> seconds stamps sends and replies (the node's clock: wall or simulated);
        with frame_timestamps a received frame's own timestamp is used when it is plausible
        on that clock (python-can stamps at receipt; socketcand: the server's send time)."""
        ids = [c.motor_id for c in configs]
        if len(set(ids)) != len(ids):
            raise DeviceConfigError(f'motor_ids: duplicate CAN id in {ids}')
        missing = {c.channel for c in configs} - set(buses)
        if missing:
            raise DeviceConfigError(f'can_channel: no bus opened for {sorted(missing)}')
        self.configs = configs
        self.buses = buses
        self.clock = clock
        self.frame_timestamps = frame_timestamps
        self.states = [MotorState() for _ in configs]
        self._index = {c.motor_id: i for i, c in enumerate(configs)}
        self.malformed_frames = 0  # wrong DLC
        self.unknown_id_frames = 0  # data[0] is none of our motors
        self.frames_sent = {ch: 0 for ch in buses}
        self.frames_received = {ch: 0 for ch in buses}
        self.send_errors = {ch: 0 for ch in buses}  # sends the transport refused
        self.latency_samples = collections.deque(maxlen=20000)  # reply latencies [s]
        self._outgoing = {}  # channel -> frames of this call, in motor order
        self._messages = [can.Message(arbitration_id=c.motor_id, is_extended_id=False,
                                      data=bytes(8)) for c in configs]

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """Shut every bus down."""
        for bus in self.buses.values():
            bus.shutdown()

    def _send(self, i: int, data: bytes) -> None:
        """Queue motor i's frame; `_flush()` puts the queued frames on their buses."""
        cfg, msg, st = self.configs[i], self._messages[i], self.states[i]
        msg.data = bytearray(data)
        msg.dlc = 8
        now = self.clock()
        while st.in_flight and now - st.in_flight[0] > LOST_AFTER_S:
            st.in_flight.popleft()  # too old to be answered any more: lost
            st.frames_lost += 1
        st.in_flight.append(now)
        st.unanswered += 1
        self._outgoing.setdefault(cfg.channel, []).append(msg)
        self.frames_sent[cfg.channel] += 1

    def _flush(self) -> None:
        """Send the queued frames, every bus even when one fails; then DeviceIOError names
        the first that failed."""
        outgoing, self._outgoing = self._outgoing, {}
        failed = None
        for channel, messages in outgoing.items():
            try:
                send_all(self.buses[channel], messages)
            except (OSError, can.CanError) as err:
                self.send_errors[channel] += 1
                failed = failed or DeviceIOError(f'CAN channel {channel!r}: send failed '
                                                 f'({_first_line(err)})')
        if failed is not None:
            raise failed

    def send_torques(self, tau_joint_nm) -> None:
        """One torque-mode command per motor (joint torques [N m] in chain order)."""
        for i, (cfg, tau) in enumerate(zip(self.configs, tau_joint_nm, strict=True)):
            t_motor = cfg.direction * tau / cfg.transmission_ratio
            self._send(i, mit.torque_command(t_motor, cfg.ranges))
        self._flush()

    def send_commands(self, tau_joint_nm, q_des_rad, v_des_rad_s, kp_nm_rad,
                      kd_nm_s_rad) -> None:
        """Feed-forward torque plus the firmware's kp (q_des - q) + kd (v_des - v) per motor.

        Joint-side values in; p_des is sent relative to the motor's last reported position
        (so multi-turn unwrapping on the host does not matter to the firmware).
        """
        for i, (cfg, st) in enumerate(zip(self.configs, self.states, strict=True)):
            d, r = cfg.direction, cfg.transmission_ratio
            p_motor = st.motor_p_raw + d * r * (q_des_rad[i] - st.q_rad)
            self._send(i, mit.encode_command(p_motor, d * v_des_rad_s[i] * r,
                                             kp_nm_rad[i] / r ** 2, kd_nm_s_rad[i] / r ** 2,
                                             d * tau_joint_nm[i] / r, cfg.ranges))
        self._flush()

    def send_special(self, frame: bytes) -> None:
        """Send a special frame (enter / exit / zero) to every motor."""
        for i in range(len(self.configs)):
            self._send(i, frame)
        self._flush()
        if frame == mit.SET_ZERO:
            for st in self.states:
                st.motor_p_rad = None  # the motor's zero moved: restart unwrapping

    def poll(self, timeout_s: float = 0.0) -> int:
        """Read replies until every motor has answered (or `timeout_s` passed), then drain what
        is queued; returns the number of valid replies."""
        deadline = time.monotonic() + timeout_s
        received = 0
        for channel, bus in self.buses.items():
            mine = [st for cfg, st in zip(self.configs, self.states, strict=True)
                    if cfg.channel == channel]
            while True:
                waiting = any(st.in_flight for st in mine)
                try:
                    msg = bus.recv(max(0.0, deadline - time.monotonic()) if waiting else 0.0)
                except (OSError, can.CanError) as err:
                    raise DeviceIOError(f'CAN channel {channel!r}: receive failed '
                                        f'({_first_line(err)})') from err
                if msg is None:
                    break
                self.frames_received[channel] += 1
                received += self.handle_frame(msg)
        return received

    def handle_frame(self, msg: can.Message) -> int:
        """Decode one received frame; malformed or foreign frames are counted and dropped."""
        if msg.is_error_frame or msg.is_remote_frame:
            self.malformed_frames += 1
            return 0
        try:
            reply_id = msg.data[0] if len(msg.data) else -1
            i = self._index.get(reply_id)
            if i is None:
                self.unknown_id_frames += 1
                return 0
            reply = mit.decode_reply(bytes(msg.data), self.configs[i].ranges)
        except MalformedFrameError:
            self.malformed_frames += 1
            return 0
        now = self.clock()
        stamp = msg.timestamp if self.frame_timestamps and 0.0 < now - msg.timestamp < 1.0 \
            else now
        self._apply_reply(i, reply, stamp)
        return 1

    def _apply_reply(self, i: int, reply: mit.MitReply, now_s: float) -> None:
        cfg, st = self.configs[i], self.states[i]
        st.motor_p_rad = mit.unwrap(st.motor_p_rad, reply.p, cfg.ranges.p_max)
        st.motor_p_raw = reply.p
        st.q_rad = cfg.direction * st.motor_p_rad / cfg.transmission_ratio + cfg.zero_offset_rad
        st.qd_rad_s = cfg.direction * reply.v / cfg.transmission_ratio
        st.tau_nm = cfg.direction * reply.t * cfg.transmission_ratio
        st.temperature_c, st.error = reply.temperature_c, reply.error
        st.reply_time_s = now_s
        st.unanswered = 0
        if st.in_flight:  # a reply answers the oldest command in flight (CAN keeps order)
            st.latency_s = now_s - st.in_flight.popleft()
            self.latency_samples.append(st.latency_s)
