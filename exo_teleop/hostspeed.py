"""How much of its cores the machine gives now: the wall time of a fixed workload that uses
none of the project's code. A virtual machine whose host is busy elsewhere runs everything
slower, the project's code and this alike; the tests judge their timing bounds only on a
machine that runs it near its quiet time (test/ros_helpers.judged_on_a_working_host), and the
benches record it beside their figures."""

import statistics
import time

import numpy as np

QUIET_S = 0.050  # workload_s() on the 2-core test machine when quiet (49.4-52 ms)


def workload_s() -> float:
    """Wall time of a fixed mix of small numpy products and Python lists (the kind of work
    the loop does), none of it the project's."""
    a = np.arange(16.0).reshape(4, 4) / 16.0
    v = np.ones(4)
    kept = {}
    start = time.perf_counter()
    for i in range(20000):
        v = a @ v + 0.5
        v /= float(v.max())
        kept[i % 64] = [x * 1.0001 for x in v.tolist()]
    return time.perf_counter() - start


def now_s() -> float:
    """The median of three workload_s()."""
    return statistics.median(workload_s() for _ in range(3))
