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


def promote_other_threads(priority: int, errors: list, exclude=()) -> list[str]:
    """SCHED_FIFO `priority` for every other Python thread of this process that is alive now
    (by its kernel thread id), but those in `exclude`; returns their names. In a process whose
    real-time thread shares the GIL with them, a normal thread preempted while it holds the
    GIL stalls the real-time one (priority inversion)."""
    import threading
    me = threading.current_thread()
    promoted = []
    for thread in threading.enumerate():
        if thread is me or thread in exclude or thread.native_id is None:
            continue
        try:
            os.sched_setscheduler(thread.native_id, os.SCHED_FIFO, os.sched_param(priority))
            promoted.append(thread.name)
        except OSError as err:
            errors.append(f'thread {thread.name} priority {priority}: {err} (normal scheduling)')
    return promoted


def fifo_preexec(priority: int, then=None):
    """preexec_fn for subprocess.Popen: the child, and every thread it will start, at
    SCHED_FIFO `priority`, or at normal scheduling with 0 (whatever the parent runs at);
    refused (no right), it stays normal; see `scheduling_of`. `then`: another preexec_fn to
    run after it."""
    def preexec() -> None:
        try:
            if priority:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            else:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass
        if then is not None:
            then()
    return preexec


def scheduling_of(pid: int) -> str:
    """'SCHED_FIFO N' or 'normal' for process `pid` (its main thread)."""
    try:
        if os.sched_getscheduler(pid) == os.SCHED_FIFO:
            return f'SCHED_FIFO {os.sched_getparam(pid).sched_priority}'
    except OSError:
        return 'unknown'
    return 'normal'
