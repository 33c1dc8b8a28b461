"""The loop thread (nodes/rt_loop.py) alone, no ROS: stage order, lockstep time and schedule,
pacing to absolute deadlines, overruns skipped (never caught up), a failing stage."""

import threading
import time

import pytest

from exo_teleop.nodes.rt_loop import LOCKSTEP_START_S, LoopParams, RealTimeLoop

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone


def run_until(loop: RealTimeLoop, predicate, timeout_s: float = 10.0) -> None:
    loop.start()
    deadline = time.monotonic() + timeout_s
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.005)
    loop.stop()


def test_lockstep_runs_step_read_write_in_order_at_simulated_times():
    calls = []
    done = threading.Event()
    loop = RealTimeLoop(LoopParams(rate_hz=100.0, lockstep=True, speed=0.0, duration_s=0.05),
                        now_s=time.time, publish_clock=lambda t: calls.append(('clock', t)),
                        on_done=done.set)
    loop.add_stage('write', lambda t, dt: calls.append(('write', t, dt)), order=20)
    loop.add_stage('read', lambda t, dt: calls.append(('driver read', t, dt)), order=20)
    loop.add_stage('read', lambda t, dt: calls.append(('ft read', t, dt)), order=10)
    loop.add_stage('step', lambda t, dt: calls.append(('plant', t, dt)), order=0)
    loop.at(LOCKSTEP_START_S + 0.02, 'enable', lambda: calls.append(('enable', loop.t_s)))
    run_until(loop, done.is_set)
    assert done.is_set()
    kinds = [c[0] for c in calls]
    # 5 cycles of 10 ms (0.05 s): clock, plant, ft read, driver read, write; the action at
    # the end of the cycle whose time it is
    cycle = ['clock', 'plant', 'ft read', 'driver read', 'write']
    assert kinds == cycle * 3 + ['enable'] + cycle * 2, kinds
    times = [c[1] for c in calls if c[0] == 'clock']
    assert times == pytest.approx([LOCKSTEP_START_S + 0.01 * k for k in range(5)], abs=1e-12)
    assert all(c[2] == pytest.approx(0.01) for c in calls if c[0] == 'write')
    assert [c for c in calls if c[0] == 'enable'][0][1] == pytest.approx(LOCKSTEP_START_S + 0.02)


def test_real_time_paces_to_deadlines_and_skips_missed_cycles():
    """A 50 ms stall in one cycle at 200 Hz: about 10 deadlines are skipped, not caught up
    (no burst of short cycles afterwards); the period handed on is the measured one."""
    starts, periods = [], []

    def stage(t, dt):
        starts.append(time.perf_counter())
        periods.append(dt)
        if len(starts) == 20:
            time.sleep(0.05)
    loop = RealTimeLoop(LoopParams(rate_hz=200.0, freeze_gc=False), now_s=time.time)
    loop.add_stage('read', stage)
    run_until(loop, lambda: len(starts) >= 60)
    gaps = [b - a for a, b in zip(starts, starts[1:], strict=False)]
    assert 8 <= loop.overruns <= 12, loop.overruns
    after = gaps[20:30]
    # no catching up: the cycles after the stall are not crammed together. Catching up the
    # ~10 missed deadlines would start ~10 cycles back to back; a host hiccup that delays one
    # cycle's start makes that gap long and the next one short, so at most two short ones
    short = [g for g in after if g <= 0.002]
    assert len(short) <= 2, after
    assert max(periods[20:22]) > 0.04  # the stall is in the measured period
    assert loop.max_gap_s > 0.045


def test_a_failing_stage_faults_the_devices_and_the_loop_goes_on():
    reasons, cycles = [], []

    def bad(t, dt):
        cycles.append(t)
        if len(cycles) == 3:
            raise RuntimeError('boom')
    loop = RealTimeLoop(LoopParams(rate_hz=500.0, freeze_gc=False), now_s=time.time)
    loop.fault_hooks.append(reasons.append)
    loop.add_stage('read', bad)
    run_until(loop, lambda: len(cycles) >= 10)
    assert len(cycles) >= 10 and loop.stage_errors == 1
    assert reasons == ["loop stage raised RuntimeError('boom')"]


@pytest.mark.parametrize('kind', ['sleeps', 'computes'])
def test_cpu_time_per_cycle_counts_computing_not_sleeping(kind):
    """A stage that sleeps 4 ms costs the loop 4 ms of wall time and no CPU; one that burns
    2 ms of its thread's CPU time costs at least that much of both. (Host speed does not
    matter: the burn is measured in CPU time, a sleep is at least its length.)"""
    def sleeps(t, dt):
        time.sleep(0.004)

    def computes(t, dt):
        end = time.thread_time() + 0.002
        while time.thread_time() < end:
            pass
    stats = []
    loop = RealTimeLoop(LoopParams(rate_hz=100.0, lockstep=True, speed=0.0, duration_s=1.5,
                                   freeze_gc=False), now_s=time.time, on_stats=stats.append)
    loop.add_stage('read', {'sleeps': sleeps, 'computes': computes}[kind])
    run_until(loop, loop.done)
    assert stats, 'no statistics after 1 s of loop time'
    s = stats[0]
    if kind == 'sleeps':
        assert s['busy_p50_ms'] >= 4.0 and s['cpu_p50_ms'] < 1.0, s
    else:
        assert s['cpu_p50_ms'] >= 2.0 and s['busy_p50_ms'] >= s['cpu_p50_ms'] - 0.05, s


def test_bad_loop_parameters_are_refused_by_name():
    with pytest.raises(ValueError, match='rate_hz'):
        LoopParams(rate_hz=0.0)
    with pytest.raises(ValueError, match='thread_priority'):
        LoopParams(thread_priority=120)
    with pytest.raises(ValueError, match='speed'):
        LoopParams(speed=-1.0)
