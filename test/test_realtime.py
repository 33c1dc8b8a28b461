"""exo_teleop.realtime: the scheduling a child process starts with, read back from the kernel."""

import os
import subprocess
import threading

import pytest

from exo_teleop.realtime import fifo_preexec, promote_thread

pytestmark = [pytest.mark.realtime,  # judged in real time: `make test` runs it alone
              pytest.mark.skipif(os.geteuid() != 0,
                                 reason='SCHED_FIFO needs root (CAP_SYS_NICE) here')]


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
