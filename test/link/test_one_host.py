"""The one-host Zenoh deployment (`bringup --teleop --set teleop_bridge.remote=zenoh`, the
README's and `make demo-teleop-zenoh`'s): the bringup makes a CA and the certificates in its
log directory, starts a router on 127.0.0.1 and remote_sim with the follower's end of the
link in its process; the link comes up with the follower as the leader's peer."""

import os
import subprocess
import sys
import time

import pytest
from ros_helpers import descendants_of, output_of, start_logged, thread_scheduling, wait_for

pytestmark = pytest.mark.realtime  # real-time scheduling read back: `make test` runs it alone

CLI = [sys.executable, '-m', 'exo_teleop.tools.cli']


def cmdline(pid: int) -> str:
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            return f.read().replace(b'\0', b' ').decode()
    except OSError:  # ended meanwhile
        return ''


def test_the_link_comes_up_through_the_router_which_runs_above_the_follower(tmp_path):
    """`link status` shows the link up with the follower as its peer; read back from the
    kernel, every thread of the router runs SCHED_FIFO 26, one above remote_sim's 25, and
    remote_sim's Zenoh threads (rx-, tx-) one above it, at 26: a hop through the router does
    not wait for the follower's cycle to block."""
    proc = start_logged([*CLI, 'bringup', '--teleop', '--duration', '30', '--log-dir',
                         str(tmp_path), '--set', 'teleop_bridge.remote=zenoh'],
                        tmp_path / 'bringup.out')
    try:
        assert wait_for(lambda: 'motors enabled' in output_of(proc) or proc.poll() is not None,
                        90.0, 0.1), output_of(proc)[-3000:]
        end = time.monotonic() + 20.0
        while True:
            status = subprocess.run([*CLI, 'link', 'status'], capture_output=True, text=True,
                                    timeout=60)
            if 'link        up, peer follower' in status.stdout or time.monotonic() > end:
                break
            time.sleep(0.5)
        assert 'link        up, peer follower' in status.stdout, (status, output_of(proc))
        procs = {pid: cmdline(pid) for pid in descendants_of(proc.pid)}
        router = [p for p, cmd in procs.items() if ' link router ' in f'{cmd} ']
        follower = [p for p, cmd in procs.items() if 'remote_sim' in cmd and p not in router]
        assert len(router) == 1 and len(follower) == 1, procs
        fifo = os.SCHED_FIFO
        router_threads = thread_scheduling(router[0])
        assert set().union(*router_threads.values()) == {(fifo, 26)}, router_threads
        follower_threads = thread_scheduling(follower[0])
        zenoh = {n: p for n, p in follower_threads.items() if n.startswith(('rx-', 'tx-'))}
        assert zenoh and set().union(*zenoh.values()) == {(fifo, 26)}, follower_threads
        assert (fifo, 25) in set().union(*follower_threads.values()), follower_threads
    finally:
        proc.terminate()
        proc.wait(timeout=60)
