"""`rt_loop`: the node that owns the real-time loop of a composed process (compose.py).

It is built first, so that the device nodes built after it find the loop and register their
read / write stages with it instead of starting threads of their own. It publishes the loop's
timing on /diagnostics once a second ('rt_loop: loop': rate, busy time, lateness, overruns,
state age at send) and, in lockstep, /clock at every cycle.

Parameters (read-only): rate_hz, thread_priority (SCHED_FIFO 1..99, 0 = normal),
cpu_affinity (CPU numbers, empty = any), freeze_gc.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.time import Time
from rosgraph_msgs.msg import Clock

from .common import ParameterError, declare, diag_status, publish_diagnostics
from .intra import TopicNode
from .rt_loop import LoopParams, RealTimeLoop

LATE_WARN_FRACTION = 0.005  # more late cycles than this in a second: WARN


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
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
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
