"""How fast the machine runs a thread now: the CPU time of a fixed workload that uses none of
the project's code. A virtual machine whose host is busy elsewhere runs everything slower, the
project's code and this alike; the tests judge their timing bounds only on a machine that runs
it near its quiet time (test/ros_helpers.judged_on_a_working_host), and the benches record it
beside their figures.

CPU time, not wall time: a session's real-time processes beside the workload make it wait for
a core, and that wait is the session's load, not the machine's speed (beside a
recorded session on 2 cores, the workload took 222-329 ms of wall time and 79-81 ms of CPU).
Time the host takes the virtual CPU away is counted in the thread's CPU time here (the guest
is not told of it: /proc/stat's steal stays near 0), so a slowed host still reads slow."""

import statistics
import time

import numpy as np

QUIET_S = 0.050  # workload_s() on the 2-core test machine when quiet (49.4-52 ms)


def workload_s() -> float:
    """CPU time [s] of the calling thread for a fixed mix of small numpy products and Python
    lists (the kind of work the loop does), none of it the project's."""
    a = np.arange(16.0).reshape(4, 4) / 16.0
    v = np.ones(4)
    kept = {}
    start = time.thread_time()
    for i in range(20000):
        v = a @ v + 0.5
        v /= float(v.max())
        kept[i % 64] = [x * 1.0001 for x in v.tolist()]
    return time.thread_time() - start


def now_s() -> float:
    """The median of three workload_s()."""
    return statistics.median(workload_s() for _ in range(3))
