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


def promote_normal_threads(priority: int, errors: list) -> int:
    """SCHED_FIFO `priority` for every thread of this process that still runs at normal
    scheduling (read from /proc/self/task: Python threads and the middleware's own, such as
    Fast DDS's receive and asynchronous-send threads); returns how many. In a process whose
    real-time thread shares the GIL with them, a normal thread preempted while it holds the
    GIL stalls the real-time one (priority inversion), and a starved middleware thread
    delays what the process sends and receives."""
    count = 0
    for tid in map(int, os.listdir('/proc/self/task')):
        try:
            if os.sched_getscheduler(tid) != os.SCHED_OTHER:
                continue
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            count += 1
        except OSError as err:  # gone meanwhile, or no right
            errors.append(f'thread {tid} priority {priority}: {err} (normal scheduling)')
    return count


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
