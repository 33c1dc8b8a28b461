"""Real-time scheduling (Linux SCHED_FIFO) of the calling thread and of child processes;
shared by the real-time loop, a standalone driver, the emulated devices of the mock (which
model hardware: a motor's firmware is not preempted by the host's load) and the processes the
bringup starts."""

import os
import threading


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


def _threads_named(prefixes: tuple[str, ...]):
    """(thread id, name) of each of this process's threads whose name starts with one of
    `prefixes` (from /proc/self/task; a thread that ended meanwhile is left out)."""
    for task in sorted(os.listdir('/proc/self/task')):
        try:
            with open(f'/proc/self/task/{task}/comm') as f:
                name = f.read().strip()
        except OSError:
            continue
        if name.startswith(prefixes):
            yield int(task), name


def promote_dds_threads(priority: int, errors: list) -> int:
    """SCHED_FIFO `priority` for this process's DDS threads (Fast DDS names them `dds.*`:
    reception, events, async writes), started with the first node's DDS participant at the
    scheduling of the thread that created it; call it after the nodes are made. A real-time
    process that receives over DDS (the loop's commands from a controller of its own, a
    follower's wrench, a service call) would else get them only when no normal process wants
    the core. Returns how many."""
    if not priority:
        return 0
    promoted = 0
    for tid, _ in _threads_named(('dds.',)):
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            promoted += 1
        except OSError as err:  # the thread ended, or no right
            if not isinstance(err, (FileNotFoundError, ProcessLookupError)):
                errors.append(f'DDS threads at SCHED_FIFO {priority}: {err} (normal)')
                return promoted
    return promoted


ZENOH_THREADS = ('rx-', 'tx-', 'net-', 'app-', 'acc-')  # the Zenoh runtimes' thread names


def promote_zenoh_threads(done: set) -> int:
    """SCHED_FIFO one above the calling thread for this process's Zenoh threads (its
    runtimes: `rx-*` reads and decrypts the links and runs a link end's callbacks, `tx-*`,
    `net-*`, `app-*`, `acc-*`), when the calling thread runs SCHED_FIFO; nothing at normal
    scheduling. Zenoh starts them at the scheduling of the process and some only once a link
    is up, so call it again later; `done` holds the thread ids already set (filled here). At
    the owner's own priority a sample waits for the owner's thread to block before Zenoh's
    threads run (FIFO does not share a core between equals), and for each of the hops
    between them: a pose reached remote_sim's 1 kHz cycle a cycle later than over DDS, whose
    one reception thread hands it over directly. Returns how many were set now."""
    try:
        if os.sched_getscheduler(0) != os.SCHED_FIFO:
            return 0
        priority = min(os.sched_getparam(0).sched_priority + 1, 99)
    except (OSError, AttributeError):
        return 0
    promoted = 0
    for tid, _ in _threads_named(ZENOH_THREADS):
        if tid in done:
            continue
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        except OSError:  # the thread ended, or no right: it stays as it was
            continue
        done.add(tid)
        promoted += 1
    return promoted


def thread_count() -> int:
    """This process's threads now (/proc/self/stat: one read, about 20 us against about 0.3-0.7
    ms to read every thread's name)."""
    with open('/proc/self/stat', 'rb') as f:
        return int(f.read().rsplit(b')', 1)[1].split()[17])


class ZenohThreadPromoter:
    """promote_zenoh_threads, called as often as a caller likes, that reads the threads'
    names only when the process's thread count changed, or RECHECK_S after it last did (a
    thread that started as another ended leaves the count as it was)."""

    RECHECK_S = 10.0

    def __init__(self):
        self.promoted: set[int] = set()  # the thread ids set (promote_zenoh_threads' done)
        self._count, self._next_walk_s = -1, 0.0

    def __call__(self, now_s: float) -> int:
        """Promote what is new; now_s is the caller's monotonic time [s]. Returns how many."""
        count = thread_count()
        if count == self._count and now_s < self._next_walk_s:
            return 0
        self._count, self._next_walk_s = count, now_s + self.RECHECK_S
        return promote_zenoh_threads(self.promoted)


def promote_python_threads(priority: int, errors: list) -> int:
    """SCHED_FIFO `priority` for every Python thread of this process still at normal
    scheduling (a helper started before the process was promoted: the recorder's writer,
    say). Every Python thread takes turns at the GIL with the loop: a normal one that a busy
    desktop preempts while it holds the GIL stalls the loop for as long (priority inversion;
    a browser drawing the live view took the loop from 1000 to 680-980 Hz that way). Returns
    how many."""
    if not priority:
        return 0
    promoted = 0
    for thread in threading.enumerate():
        tid = thread.native_id
        try:
            if tid is None or os.sched_getscheduler(tid) != os.SCHED_OTHER:
                continue
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            promoted += 1
        except OSError as err:  # the thread ended, or no right
            if not isinstance(err, (FileNotFoundError, ProcessLookupError)):
                errors.append(f'Python threads at SCHED_FIFO {priority}: {err} (normal)')
                return promoted
    return promoted


def promote_process(priority: int, errors: list) -> None:
    """SCHED_FIFO `priority` for the calling thread, this process's DDS threads and every
    other Python thread still at normal scheduling: what a real-time process does once its
    nodes are made, one below its loop thread (they all share the loop's GIL or feed it)."""
    try_promote_thread(priority, errors)
    promote_dds_threads(priority, errors)
    promote_python_threads(priority, errors)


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
