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


DDS_THREADS_SCRIPT = r'''
import os, rclpy
from exo_teleop.realtime import promote_dds_threads
rclpy.init()
node = rclpy.create_node('dds_threads')  # the DDS participant, and its threads, start here
errors = []
print('promoted', promote_dds_threads(12, errors), errors)
for task in sorted(os.listdir('/proc/self/task')):
    name = open(f'/proc/self/task/{task}/comm').read().strip()
    print(name, os.sched_getscheduler(int(task)), os.sched_getparam(int(task)).sched_priority)
node.destroy_node()
rclpy.shutdown()
'''


def test_the_dds_threads_of_a_node_are_promoted_and_only_they():
    """In a process of its own with a node (its DDS participant starts Fast DDS's `dds.*`
    threads): those at SCHED_FIFO 12 afterwards, read back from the kernel; the main thread
    left as it was."""
    import sys
    out = subprocess.run([sys.executable, '-c', DDS_THREADS_SCRIPT], capture_output=True,
                         text=True, timeout=60, check=True).stdout.splitlines()
    threads = [line.split() for line in out[1:]]
    dds = [t for t in threads if t[0].startswith('dds.')]
    assert len(dds) >= 2, out  # reception and event threads at least
    assert all((int(t[1]), int(t[2])) == (os.SCHED_FIFO, 12) for t in dds), out
    main = threads[0]  # the lowest thread id: the main thread
    assert (int(main[1]), int(main[2])) == (os.SCHED_OTHER, 0), out
    assert out[0] == f'promoted {len(dds)} []', out


PYTHON_THREADS_SCRIPT = r'''
import os, threading
from exo_teleop.realtime import promote_python_threads, promote_thread
stop = threading.Event()
def helper(priority):
    if priority:
        promote_thread(priority)
    stop.wait()
threads = [threading.Thread(target=helper, args=(p,), name=f'helper{i}')
           for i, p in enumerate((0, 0, 20))]
for t in threads:
    t.start()
promote_thread(15)  # the main thread: already real-time, as compose's is
errors = []
print('promoted', promote_python_threads(12, errors), errors)
for t in threads:
    tid = t.native_id
    print(t.name, os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
print('main', os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
stop.set()
'''


def test_every_python_thread_left_normal_is_promoted_and_no_other():
    """Two helper threads started at normal scheduling (as the recorder's writer is, before
    compose promotes its process) end at SCHED_FIFO 12, read back from the kernel; a helper
    at SCHED_FIFO 20 and the main thread at 15 keep theirs."""
    import sys
    out = subprocess.run([sys.executable, '-c', PYTHON_THREADS_SCRIPT], capture_output=True,
                         text=True, timeout=60, check=True).stdout.splitlines()
    fifo = str(os.SCHED_FIFO)
    assert out == ['promoted 2 []', f'helper0 {fifo} 12', f'helper1 {fifo} 12',
                   f'helper2 {fifo} 20', f'main {fifo} 15'], out


ZENOH_THREADS_SCRIPT = r'''
import json, os, time, zenoh
from exo_teleop.realtime import promote_zenoh_threads
def config(**kw):
    return zenoh.Config.from_json5(json.dumps(dict(
        kw, scouting={'multicast': {'enabled': False}, 'gossip': {'enabled': False}})))
port = int(os.environ['PORT'])
listener = zenoh.open(config(mode='peer', listen={'endpoints': [f'tcp/127.0.0.1:{port}']}))
talker = zenoh.open(config(mode='peer', connect={'endpoints': [f'tcp/127.0.0.1:{port}']}))
ring = listener.declare_subscriber('t/**', zenoh.handlers.RingChannel(8))
end = time.monotonic() + 10
while not list(talker.info.peers_zid()) and time.monotonic() < end:
    time.sleep(0.05)
while time.monotonic() < end:  # a link up and a sample read: every runtime started
    talker.put('t/x', b'x')
    if ring.try_recv() is not None:
        break
    time.sleep(0.05)
done = set()
print('promoted', promote_zenoh_threads(done), 'again', promote_zenoh_threads(done))
for task in sorted(os.listdir('/proc/self/task')):
    name = open(f'/proc/self/task/{task}/comm').read().strip()
    print(name, os.sched_getscheduler(int(task)), os.sched_getparam(int(task)).sched_priority)
talker.close()
listener.close()
'''


@pytest.mark.parametrize('priority', [0, 20])
def test_the_zenoh_threads_run_one_above_a_fifo_owner_and_alone_at_normal(priority):
    """A process at SCHED_FIFO 20 with two Zenoh sessions linked over 127.0.0.1: Zenoh's
    threads (rx-, tx-, net-, app-, acc-) at 21 afterwards, read back from the kernel, once
    (a second call finds none left); the main thread and every other thread keep 20. At
    normal scheduling nothing changes."""
    import sys

    from ros_helpers import free_port
    proc = subprocess.run([sys.executable, '-c', ZENOH_THREADS_SCRIPT], capture_output=True,
                          text=True, timeout=60, env=dict(os.environ, PORT=str(free_port())),
                          preexec_fn=fifo_preexec(priority))  # noqa: PLW1509
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = proc.stdout.splitlines()
    threads = [line.rsplit(' ', 2) for line in out[1:]]
    zenoh_threads = [t for t in threads if t[0].startswith(('rx-', 'tx-', 'net-', 'app-',
                                                            'acc-'))]
    others = [t for t in threads if t not in zenoh_threads]
    assert {t[0].split('-')[0] for t in zenoh_threads} >= {'rx', 'tx', 'net'}, out
    if priority:
        want_zenoh, want_other = (os.SCHED_FIFO, priority + 1), (os.SCHED_FIFO, priority)
        assert out[0] == f'promoted {len(zenoh_threads)} again 0', out
    else:
        want_zenoh = want_other = (os.SCHED_OTHER, 0)
        assert out[0] == 'promoted 0 again 0', out
    assert all((int(t[1]), int(t[2])) == want_zenoh for t in zenoh_threads), out
    assert all((int(t[1]), int(t[2])) == want_other for t in others), out


PROMOTER_SCRIPT = r'''
import os, threading
from exo_teleop.realtime import ZenohThreadPromoter
def named(name, ready, rename=None, renamed=None):
    def run():
        with open(f'/proc/self/task/{threading.get_native_id()}/comm', 'w') as f:
            f.write(name)
        ready.set()
        if rename:
            renamed.wait()
            with open(f'/proc/self/task/{threading.get_native_id()}/comm', 'w') as f:
                f.write(rename)
        stop.wait()
    return threading.Thread(target=run, daemon=True)
stop, later, renamed = threading.Event(), threading.Event(), threading.Event()
promote = ZenohThreadPromoter()
a_ready, b_ready = threading.Event(), threading.Event()
b = named('other', b_ready, rename='tx-b', renamed=renamed)
b.start(); b_ready.wait()
print(promote(0.0))  # no Zenoh thread yet
a = named('rx-a', a_ready); a.start(); a_ready.wait()
print(promote(1.0))  # one thread more: rx-a
renamed.set()
while open(f'/proc/self/task/{b.native_id}/comm').read().strip() != 'tx-b':
    pass
print(promote(2.0))  # as many threads as before: not looked at
print(promote(1.0 + ZenohThreadPromoter.RECHECK_S + 0.5))  # the recheck finds tx-b
for t in (a, b):
    print(os.sched_getscheduler(t.native_id), os.sched_getparam(t.native_id).sched_priority)
stop.set()
'''


def test_the_promoter_reads_the_names_when_the_thread_count_changes_or_at_its_recheck():
    """At SCHED_FIFO 20: a thread named rx-a started after the first call is set to 21 at
    the next; a thread renamed tx-b (the count unchanged) is left until the recheck, then
    set too (read back from the kernel)."""
    import sys
    proc = subprocess.run([sys.executable, '-c', PROMOTER_SCRIPT], capture_output=True,
                          text=True, timeout=60, preexec_fn=fifo_preexec(20))  # noqa: PLW1509
    assert proc.returncode == 0, proc.stderr[-2000:]
    fifo = str(os.SCHED_FIFO)
    assert proc.stdout.split('\n')[:-1] == ['0', '1', '0', '1', f'{fifo} 21', f'{fifo} 21'], \
        proc.stdout
