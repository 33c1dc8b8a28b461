"""exo_teleop.realtime: the scheduling a child process starts with, read back from the kernel."""

import os
import subprocess
import threading

import pytest

from exo_teleop.realtime import fifo_preexec, promote_thread

pytestmark = pytest.mark.skipif(os.geteuid() != 0,
                                reason='SCHED_FIFO needs root (CAP_SYS_NICE) here')


def child_policies_from_a_fifo_thread(preexec_fn) -> tuple[int, int]:
    """(policy, priority) of `sleep` started from a thread at SCHED_FIFO 10."""
    out = {}

    def start():
        promote_thread(10)
        proc = subprocess.Popen(['sleep', '5'], preexec_fn=preexec_fn)  # noqa: PLW1509
        try:
            out['policy'] = os.sched_getscheduler(proc.pid)
            out['priority'] = os.sched_getparam(proc.pid).sched_priority
        finally:
            proc.kill()
            proc.wait()
    thread = threading.Thread(target=start)
    thread.start()
    thread.join()
    return out['policy'], out['priority']


def test_a_child_inherits_fifo_unless_told_otherwise():
    assert child_policies_from_a_fifo_thread(None) == (os.SCHED_FIFO, 10)  # what Linux does
    assert child_policies_from_a_fifo_thread(fifo_preexec(0)) == (os.SCHED_OTHER, 0)
    assert child_policies_from_a_fifo_thread(fifo_preexec(25)) == (os.SCHED_FIFO, 25)


def test_then_runs_in_the_child_after_the_scheduling(tmp_path):
    """`then` (the bringup's die-with-parent) runs in the child, which is already normal."""
    mark = tmp_path / 'policy'

    def then():
        mark.write_text(str(os.sched_getscheduler(0)))
    assert child_policies_from_a_fifo_thread(fifo_preexec(0, then)) == (os.SCHED_OTHER, 0)
    assert mark.read_text() == str(os.SCHED_OTHER)


def test_promote_normal_threads_reaches_every_normal_thread_and_leaves_the_others():
    """A normal Python thread is promoted; one already at SCHED_FIFO 12 keeps its priority
    (both read back from the kernel by thread id)."""
    import time

    from exo_teleop.realtime import promote_normal_threads
    ids, stop = {}, threading.Event()

    def park(name, priority):
        if priority:
            promote_thread(priority)
        ids[name] = threading.get_native_id()
        stop.wait(10.0)
    threads = [threading.Thread(target=park, args=('normal', 0)),
               threading.Thread(target=park, args=('fifo', 12))]
    for thread in threads:
        thread.start()
    while len(ids) < 2:
        time.sleep(0.01)
    me = threading.get_native_id()
    try:
        errors = []
        assert promote_normal_threads(7, errors) >= 2, errors  # the parked one and this one
        assert os.sched_getscheduler(ids['normal']) == os.SCHED_FIFO
        assert os.sched_getparam(ids['normal']).sched_priority == 7
        assert os.sched_getparam(ids['fifo']).sched_priority == 12
    finally:
        stop.set()
        for thread in threads:
            thread.join()
        os.sched_setscheduler(me, os.SCHED_OTHER, os.sched_param(0))
        for tid in map(int, os.listdir('/proc/self/task')):  # back to normal for the suite
            try:
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            except OSError:
                pass
