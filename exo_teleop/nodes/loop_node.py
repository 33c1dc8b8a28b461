"""`rt_loop`: the node that owns the real-time loop of a composed process (compose.py).

It is built first, so that the device nodes built after it find the loop and register their
read / write stages with it instead of starting threads of their own. It publishes the loop's
timing on /diagnostics once a second ('rt_loop: loop': rate, busy time, lateness, overruns,
state age at send) and, in lockstep, /clock at every cycle.

It also starts the broadcaster (nodes/broadcast.py) before any other node is built, so that
no composed topic gets a DDS writer in this process: subscribers outside get the topics
from the broadcaster's process, at most `outside_rate_hz` per publisher (the topics in
`outside_full_rate` at every message), and the loop thread never publishes to DDS. In
lockstep there is none (nothing is real time there): the topics are published on DDS while
someone outside listens.

Parameters (read-only): rate_hz, thread_priority (SCHED_FIFO 1..99, 0 = normal),
cpu_affinity (CPU numbers, empty = any), freeze_gc, broadcast, outside_rate_hz,
outside_full_rate, broadcast_priority; chain, previous_cycle, at_write (the cycle's order,
nodes/chain.py: compose builds the nodes in that order and checks it).
"""

import os

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.time import Time
from rosgraph_msgs.msg import Clock

from .broadcast import diagnostics_qos
from .common import ParameterError, declare, diag_status, publish_diagnostics
from .intra import TopicNode
from .rt_loop import LoopParams, RealTimeLoop

LATE_WARN_FRACTION = 0.005  # more late cycles than this in a second: WARN
OUTSIDE_RATE_HZ = 50.0  # per publisher: what a plot or the live view needs (arm motion < 10 Hz)
BROADCAST_PRIORITY = 31  # below the loop (50) and the emulated devices (40), above outside clients


class LoopNode(TopicNode):
    """Owner of the RealTimeLoop (see the module docstring)."""

    NAME = 'rt_loop'

    def __init__(self, hub, *, lockstep: bool = False, speed: float = 1.0,
                 duration_s: float = 0.0, on_done=None, **kwargs):
        super().__init__(self.NAME, **kwargs)
        try:
            params = LoopParams(
                rate_hz=declare(self, 'rate_hz', 1000.0, 'loop rate [Hz]', read_only=True,
                                min_value=1.0, max_value=5000.0),
                lockstep=lockstep, speed=speed, duration_s=duration_s,
                thread_priority=declare(self, 'thread_priority', 0,
                                        'SCHED_FIFO priority of the loop thread, 0 = normal',
                                        read_only=True, min_value=0, max_value=99),
                cpu_affinity=tuple(declare(self, 'cpu_affinity', [-1],
                                           'CPUs of the loop thread ([-1] = any)',
                                           read_only=True)),
                freeze_gc=declare(self, 'freeze_gc', True, 'gc.freeze() when the loop starts',
                                  read_only=True))
        except ValueError as err:
            raise ParameterError(str(err)) from err
        if -1 in params.cpu_affinity:
            params = LoopParams(**{**params.__dict__, 'cpu_affinity': ()})
        self.chain, self.previous_cycle, self.at_write = self._declare_chain()
        self.broadcaster = None if lockstep else self._start_broadcaster(hub)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', diagnostics_qos())
        self.clock_pub = self.create_publisher(Clock, '/clock', 10) if lockstep else None
        self.loop = RealTimeLoop(params, self.now_s,
                                 publish_clock=self._publish_clock if lockstep else None,
                                 on_stats=self._on_stats, on_done=on_done,
                                 context_ok=self.context.ok, log_error=self._log_error)
        self.last_stats = {}
        hub.loop = self.loop
        self._hub = hub
        self.get_logger().info(
            f'{"lockstep" if lockstep else "real-time"} loop at {params.rate_hz:g} Hz'
            + (f', {speed:g}x' if lockstep and speed else ', as fast as it goes'
               if lockstep else ''))

    def _declare_chain(self):
        """rt_loop.chain, previous_cycle, at_write (nodes/chain.py)."""
        from . import chain
        order = [n for n in declare(self, 'chain', list(chain.DEFAULT_CHAIN), 'the composed '
                                    'nodes in the order each cycle runs them', read_only=True)
                 if n]
        try:
            previous = chain.parse_declared('previous_cycle', declare(
                self, 'previous_cycle', list(chain.DEFAULT_PREVIOUS_CYCLE), 'node:/topic '
                'inputs taken from a node later in the chain: the previous cycle\'s',
                read_only=True))
            at_write = chain.parse_declared('at_write', declare(
                self, 'at_write', list(chain.DEFAULT_AT_WRITE), 'node:/topic inputs taken '
                'only after the chain, at the write stage', read_only=True))
        except chain.ChainError as err:
            raise ParameterError(str(err)) from err
        return tuple(order), previous, at_write

    def _start_broadcaster(self, hub):
        """The composed topics' way outside (nodes/broadcast.py), or None (broadcast off)."""
        on = declare(self, 'broadcast', True, 'composed topics leave through the broadcaster '
                     'process (off: the loop publishes to DDS itself while someone listens)',
                     read_only=True)
        rate_hz = declare(self, 'outside_rate_hz', OUTSIDE_RATE_HZ, 'messages per second per '
                          'publisher for subscribers outside (0 = every message)',
                          read_only=True, min_value=0.0, max_value=1e4)
        full = [t for t in declare(self, 'outside_full_rate', [''], 'topics that go out at '
                                   'every message', read_only=True) if t]
        priority = declare(self, 'broadcast_priority', BROADCAST_PRIORITY, 'SCHED_FIFO of the '
                           'broadcaster process (0 = normal)', read_only=True, min_value=0,
                           max_value=98)
        if not on:
            return None
        from ..realtime import fifo_preexec, scheduling_of
        from .broadcast import Broadcaster
        from .common import die_with_parent
        hub.broadcaster = Broadcaster(rate_hz, tuple(full), preexec_fn=fifo_preexec(
            priority, die_with_parent(os.getpid())))
        self.get_logger().info(
            f'broadcaster (pid {hub.broadcaster.pid}, {scheduling_of(hub.broadcaster.pid)}): '
            f'outside subscribers get {rate_hz:g} Hz per publisher'
            + (f', every message of {", ".join(full)}' if full else ''))
        return hub.broadcaster

    def _publish_clock(self, t_s: float) -> None:
        """The simulated time to every node's clock; the hub keeps it too, so that now_ns()
        of a node on sim time reads it without rclpy's Clock.now() (a tenth of a lockstep
        cycle)."""
        ns = round(t_s * 1e9)
        self._hub.clock_ns = ns
        self.clock_pub.publish(Clock(clock=Time(nanoseconds=ns).to_msg()))

    def _log_error(self, text: str) -> None:
        self.get_logger().error(text, throttle_duration_sec=1.0)

    def _on_stats(self, stats: dict) -> None:
        if self.broadcaster is not None:
            stats = {**stats, **{f'outside_{k}': v for k, v in self.broadcaster.counts.items()}}
        self.last_stats = stats
        late = stats['late_cycles']
        level = DiagnosticStatus.OK
        message = (f'{stats["rate_hz"]:.0f} Hz, busy p99 {stats["busy_p99_ms"]:.2f} ms, '
                   f'{stats["overruns"]} overruns, {stats["scheduling"]}')
        if self.loop.errors:
            level, message = DiagnosticStatus.WARN, '; '.join(self.loop.errors)
        elif not self.loop.p.lockstep and late > LATE_WARN_FRACTION * stats['cycles']:
            level = DiagnosticStatus.WARN
        publish_diagnostics(self, self.diag_pub,
                            diag_status(f'{self.NAME}: loop', level, message, stats))

    def close(self) -> None:
        """Stop the loop thread (before the device nodes close their buses)."""
        self.loop.stop()
