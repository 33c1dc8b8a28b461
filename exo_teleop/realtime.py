"""Real-time scheduling of the calling thread (Linux SCHED_FIFO), shared by the real-time loop
and the emulated devices of the mock (which model hardware: a motor's firmware is not
preempted by the host's load)."""

import os


def promote_thread(priority: int) -> str:
    """SCHED_FIFO `priority` (1..99) for the calling thread; 0 leaves it alone. Returns what
    it runs at, or raises OSError (no right: CAP_SYS_NICE / root) for the caller to report."""
    if not priority:
        return 'normal'
    if not 1 <= priority <= 99:
        raise ValueError(f'priority: must be 0..99, got {priority}')
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    return f'SCHED_FIFO {priority}'


def try_promote_thread(priority: int, errors: list) -> str:
    """promote_thread, appending the reason to `errors` (and staying normal) if refused."""
    try:
        return promote_thread(priority)
    except (OSError, AttributeError) as err:
        errors.append(f'thread_priority {priority}: {err} (normal scheduling)')
        return 'normal'
