"""The real-time loop: one thread, read every device -> the chain runs -> write every device.

Shaped like ros2_control's controller manager (`ros2_control_node.cpp`): a dedicated thread,
absolute deadlines, the measured period handed to every stage, overruns counted and skipped
(the deadline jumps ahead by whole periods, never catches up), optional SCHED_FIFO priority
and CPU affinity, gc frozen after start-up. Services, parameters and outside topics stay on
the executor in the main thread; only this thread touches buses and sockets.

A cycle at time t (seconds of the nodes' clock):
1. `step` stages (lockstep only: the mock's plant and emulated devices),
2. `read` stages in their order (ft_sensor drains the RDT sockets and publishes the newest
   wrench per sensor; motor_driver drains the CAN replies and publishes /exo/joint_states,
   which carries the whole chain to /exo/command through in-process delivery),
3. `write` stages (motor_driver sends the frames of the command just produced),
4. actions scheduled for t or earlier (lockstep: enable, switch-off, ... at exact cycles).

Lockstep: t = LOCKSTEP_START_S + k * period (simulated; 0 keeps meaning "never"), /clock
is published at the start of every cycle (the composed nodes run with use_sim_time, so
every stamp and timeout follows it) and the loop
sleeps to wall deadlines of period / speed (speed 0 = as fast as it goes); it stops itself
after duration_s simulated seconds.

Timing statistics (wall clock, both modes) go on /diagnostics once a second of loop time:
rate, busy time per cycle, the loop thread's CPU time per cycle (busy minus CPU = time the
thread was ready but did not run: preempted by the host, or waiting for the GIL), lateness
of the wake-up, overruns, cycles on time, state age at send (now - the newest motor reply
when the command frames go out).
"""

import gc
import os
import threading
import time
from dataclasses import dataclass

import numpy as np

from ..core.stats import percentiles
from ..realtime import try_promote_thread

LOCKSTEP_START_S = 1.0  # simulated time of the first lockstep cycle [s]
WINDOW = 4096  # cycles kept for the percentiles of one diagnostics period (>= 1 s at 1 kHz)


@dataclass(frozen=True)
class LoopParams:
    """Pacing and scheduling of the loop thread."""

    rate_hz: float = 1000.0
    lockstep: bool = False
    speed: float = 1.0  # lockstep: simulated seconds per wall second (0 = as fast as it goes)
    duration_s: float = 0.0  # lockstep: stop after this much simulated time (0 = never)
    thread_priority: int = 0  # SCHED_FIFO priority 1..99; 0 = normal scheduling
    cpu_affinity: tuple = ()  # CPUs for the loop thread; () = any
    freeze_gc: bool = True

    def __post_init__(self):
        if not self.rate_hz > 0:
            raise ValueError(f'rate_hz: must be > 0, got {self.rate_hz}')
        if not self.speed >= 0:
            raise ValueError(f'speed: must be >= 0, got {self.speed}')
        if not 0 <= self.thread_priority <= 99:
            raise ValueError(f'thread_priority: must be 0..99, got {self.thread_priority}')


class Ring:
    """The last WINDOW samples of one statistic, no allocation per sample."""

    def __init__(self):
        self.values = np.zeros(WINDOW)
        self.n = 0

    def add(self, value: float) -> None:
        self.values[self.n % WINDOW] = value
        self.n += 1

    def take(self) -> np.ndarray:
        """The samples since the last take (at most WINDOW), and start over."""
        out = self.values[:min(self.n, WINDOW)].copy()
        self.n = 0
        return out


class RealTimeLoop:
    """The loop thread (see the module docstring). `now_s()` is the nodes' clock."""

    def __init__(self, params: LoopParams, now_s, *, publish_clock=None, on_stats=None,
                 on_done=None, context_ok=lambda: True, log_error=None):
        self.p = params
        self.period_s = 1.0 / params.rate_hz
        self.now_s = now_s
        self.publish_clock = publish_clock  # lockstep: callable(t_s) that publishes /clock
        self.on_stats = on_stats  # callable(dict) once a second of loop time
        self.on_done = on_done  # callable() when a lockstep run reaches duration_s
        self.context_ok = context_ok  # False once ROS shuts down: the loop ends quietly
        self.log_error = log_error  # callable(text), throttled by the caller
        self.fault_hooks = []  # callables(reason): a stage raised (motor_driver: zero torque)
        self.stage_errors = 0
        self.steps, self.reads, self.writes = [], [], []
        self.state_age = None  # callable() -> state age at send [s] of the last write
        self.schedule = []  # (t_s, label, callable), run in time order
        self.cycles = 0
        self.overruns = 0  # deadlines missed entirely (skipped)
        self.late_cycles = 0  # cycles that started more than half a period late
        self.busy = Ring()
        self.cpu = Ring()  # the thread's CPU time per cycle (time.thread_time)
        self.cpu_s = 0.0  # the thread's CPU time over every cycle [s]
        self.lateness = Ring()
        self.ages = Ring()
        self.max_gap_s = 0.0
        self.window_gap_s = 0.0  # since the last statistics
        self.scheduling = 'normal'
        self.t_s = 0.0
        self.errors = []
        self._stop = threading.Event()
        self._thread = None
        self._stats_t = None
        self._stats_cycles = 0

    # -- set-up -----------------------------------------------------------------------------
    def add_stage(self, kind: str, fn, order: int = 50) -> None:
        """Register fn(t_s, period_s) as a 'step', 'read' or 'write' stage (lower order
        first)."""
        stages = {'step': self.steps, 'read': self.reads, 'write': self.writes}[kind]
        stages.append((order, len(stages), fn))
        stages.sort()

    def at(self, t_s: float, label: str, fn) -> None:
        """Run fn() in the loop thread at the first cycle with t >= t_s."""
        self.schedule.append((t_s, label, fn))
        self.schedule.sort(key=lambda item: item[0])

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name='exo-rt-loop', daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=timeout_s)

    def done(self) -> bool:
        return self._stop.is_set()

    # -- the thread ---------------------------------------------------------------------------
    def _configure_thread(self) -> None:
        if self.p.cpu_affinity:
            try:
                os.sched_setaffinity(0, set(self.p.cpu_affinity))
            except OSError as err:
                self.errors.append(f'cpu_affinity {list(self.p.cpu_affinity)}: {err}')
        if self.p.thread_priority and self.p.lockstep:
            self.scheduling = 'normal (lockstep: pacing does not matter)'
        elif self.p.thread_priority:
            self.scheduling = try_promote_thread(self.p.thread_priority, self.errors)
        if self.p.freeze_gc:
            gc.collect()
            gc.freeze()

    def _run(self) -> None:
        self._configure_thread()
        if self.p.lockstep:
            wall_period = self.period_s / self.p.speed if self.p.speed > 0 else 0.0
        else:
            wall_period = self.period_s
        deadline = time.perf_counter()
        last_start = None
        k = 0
        t_prev = None
        while not self._stop.is_set():
            start = time.perf_counter()
            cpu_start = time.thread_time()
            if last_start is not None:
                self.max_gap_s = max(self.max_gap_s, start - last_start)
                self.window_gap_s = max(self.window_gap_s, start - last_start)
            last_start = start
            lateness = start - deadline
            self.lateness.add(lateness)
            if wall_period and lateness > 0.5 * wall_period:
                self.late_cycles += 1
            if self.p.lockstep:
                t = LOCKSTEP_START_S + k * self.period_s
                if self.p.duration_s and \
                        t >= LOCKSTEP_START_S + self.p.duration_s - 0.5 * self.period_s:
                    self._stop.set()  # duration_s / period cycles were run
                    if self.on_done is not None:
                        self.on_done()
                    return
                if self.publish_clock is not None:
                    self.publish_clock(t)
                period = self.period_s
            else:
                t = self.now_s()
                period = self.period_s if t_prev is None else t - t_prev
            t_prev, self.t_s = t, t
            try:
                self._cycle(t, period)
            except Exception as err:  # noqa: BLE001 - the loop must keep the motors safe
                if not self.context_ok():
                    return  # ROS is shutting down: the nodes close their devices next
                self._stage_failed(err)
            self.cycles += 1
            k += 1
            self.busy.add(time.perf_counter() - start)
            cpu_s = time.thread_time() - cpu_start
            self.cpu.add(cpu_s)
            self.cpu_s += cpu_s
            self._maybe_stats(t)
            deadline = self._sleep(deadline, wall_period)

    def _stage_failed(self, err: Exception) -> None:
        """A stage raised: count it, say it, and fault the devices (zero torque)."""
        import traceback
        self.stage_errors += 1
        reason = f'loop stage raised {err!r}'
        if self.log_error is not None:
            self.log_error(reason + '\n' + traceback.format_exc())
        for hook in self.fault_hooks:
            try:
                hook(reason)
            except Exception:  # noqa: BLE001, S110 - a hook must not stop the others
                pass

    def _cycle(self, t: float, period: float) -> None:
        for _, _, fn in self.steps:
            fn(t, period)
        for _, _, fn in self.reads:
            fn(t, period)
        for _, _, fn in self.writes:
            fn(t, period)
        if self.state_age is not None:
            age = self.state_age()
            if age is not None:
                self.ages.add(age)
        while self.schedule and self.schedule[0][0] <= t + 1e-9:
            _, _, fn = self.schedule.pop(0)
            fn()

    def _sleep(self, deadline: float, wall_period: float) -> float:
        """Sleep to the next absolute deadline; after an overrun, skip whole periods."""
        if not wall_period:
            return time.perf_counter()
        deadline += wall_period
        now = time.perf_counter()
        if now > deadline + wall_period:  # at least one whole cycle missed: skip, never catch up
            missed = int((now - deadline) / wall_period)
            self.overruns += missed
            deadline += missed * wall_period
        delay = deadline - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        return deadline

    # -- statistics ---------------------------------------------------------------------------
    def _maybe_stats(self, t: float) -> None:
        if self._stats_t is None:
            self._stats_t, self._wall_t = t, time.perf_counter()
            return
        if t - self._stats_t < 1.0 or self.on_stats is None:
            return
        wall = time.perf_counter()
        cycles = self.cycles - self._stats_cycles
        stats = {'rate_hz': cycles / max(wall - self._wall_t, 1e-9),
                 'sim_rate_hz': cycles / max(t - self._stats_t, 1e-9),
                 'cycles': self.cycles, 'overruns': self.overruns,
                 'late_cycles': self.late_cycles, 'max_gap_ms': self.max_gap_s * 1e3,
                 'window_max_gap_ms': self.window_gap_s * 1e3,
                 'scheduling': self.scheduling}
        for name, ring in (('busy', self.busy), ('cpu', self.cpu), ('lateness', self.lateness),
                           ('state_age', self.ages)):
            for key, value in percentiles(ring.take(), 1e3).items():
                stats[f'{name}_{key}_ms'] = value
        self._stats_t, self._wall_t, self._stats_cycles = t, wall, self.cycles
        self.window_gap_s = 0.0
        self.on_stats(stats)
