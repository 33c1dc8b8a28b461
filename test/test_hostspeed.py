"""hostspeed reads how fast the machine runs a thread, not how busy the machine is: with a
busy process sharing the measuring thread's one CPU, the workload's wall time grows (the
thread waits for the core half the time) while what hostspeed reports does not."""

import os
import subprocess
import sys
import time

from exo_teleop import hostspeed

BUSY = 'import time\nend = time.monotonic() + 30\nwhile time.monotonic() < end: pass\n'


def test_a_process_sharing_the_core_makes_the_wall_time_grow_not_the_reading():
    cpus = os.sched_getaffinity(0)
    one = {min(cpus)}
    os.sched_setaffinity(0, one)  # this thread; the busy child on the same CPU
    busy = subprocess.Popen([sys.executable, '-c', BUSY],
                            preexec_fn=lambda: os.sched_setaffinity(0, one))
    try:
        time.sleep(0.3)  # the child is spinning
        walls_s, readings_s = [], []
        for _ in range(3):
            start = time.perf_counter()
            readings_s.append(hostspeed.workload_s())
            walls_s.append(time.perf_counter() - start)
    finally:
        busy.kill()
        busy.wait()
        os.sched_setaffinity(0, cpus)
    # equal shares of one CPU: about twice the wall time of the CPU time, on any host speed
    for wall_s, reading_s in zip(walls_s, readings_s, strict=True):
        assert reading_s < 0.7 * wall_s, (walls_s, readings_s)
