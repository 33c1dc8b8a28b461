"""Helpers for node tests without launch_testing: an executor in a thread, waiting, probes."""

import os
import sys
import threading
import time
from pathlib import Path

from rclpy.exceptions import InvalidHandle
from rclpy.executors import SingleThreadedExecutor

from exo_teleop import hostspeed
from exo_teleop.nodes.common import GIL_SWITCH_INTERVAL_S


class Graph:
    """Nodes spinning in one background executor; `close()` stops and destroys them."""

    def __init__(self, *nodes):
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
        self.nodes = list(nodes)
        self.executor = SingleThreadedExecutor()
        for node in self.nodes:
            self.executor.add_node(node)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self._stop.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except InvalidHandle:
                # an entity destroyed from the test thread while this one built its wait set
                # (rclpy checks most handles, not a subscription's QoS event handlers): the
                # next wait set leaves it out. Without this, the thread died and every later
                # service call in the module timed out.
                continue

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def close(self):
        self._stop.set()
        self.thread.join(timeout=2.0)
        for node in self.nodes:
            self.executor.remove_node(node)
        self.executor.shutdown(timeout_sec=2.0)
        for node in self.nodes:
            if hasattr(node, 'close'):
                node.close()
            node.destroy_node()


def wait_for(predicate, timeout_s=10.0, period_s=0.01):
    """Poll until predicate() is truthy; return its value (or the last falsy one)."""
    deadline = time.monotonic() + timeout_s
    value = predicate()
    while not value and time.monotonic() < deadline:
        time.sleep(period_s)
        value = predicate()
    return value


def call(node, srv_type, name, request=None, timeout_s=5.0, attempts=3, client=None):
    """Call a service from `node` (spun elsewhere) and wait for the response.

    The request is sent again if no response came within timeout_s / attempts: with a fresh
    client, DDS can drop a response sent before the client's reply reader is matched (pass a
    `client` made early to avoid that under load). Only for services that may be called
    twice (every service here)."""
    own = client is None
    client = client or node.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=timeout_s), f'no service {name}'
    request = request or srv_type.Request()
    for _ in range(attempts):
        future = client.call_async(request)
        if wait_for(future.done, timeout_s / attempts):
            break
    assert future.done(), f'{name} did not answer'
    if own:
        node.destroy_client(client)
    return future.result()


class Recorder:
    """Keeps the messages of one topic."""

    def __init__(self, node, msg_type, topic, depth=100):
        self.messages = []
        self._node = node
        self._subscription = node.create_subscription(msg_type, topic, self.messages.append,
                                                      depth)

    def close(self):
        """Stop receiving (a busy probe starves the test thread of the GIL)."""
        if self._subscription is not None:
            self._node.destroy_subscription(self._subscription)
            self._subscription = None

    @property
    def last(self):
        return self.messages[-1] if self.messages else None


def free_port(kind=None):
    """A free 127.0.0.1 port (TCP by default; pass socket.SOCK_DGRAM for UDP)."""
    import socket
    with socket.socket(socket.AF_INET, kind or socket.SOCK_STREAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def start_logged(argv, log_path=None, **kwargs):
    """Popen with stdout and stderr to a file (`proc.log_path`; a temporary one by default),
    never to a pipe nobody reads: a full 64 kB pipe blocks the child in mid-line, and then it
    cannot even stop (a CI run kept a whole mock session alive for 30 min that way)."""
    import subprocess
    import tempfile
    if log_path is None:
        handle, log_path = tempfile.mkstemp(prefix='exo_test_', suffix='.log')
        os.close(handle)
    with open(log_path, 'w') as out:
        proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, text=True, **kwargs)
    proc.log_path = Path(log_path)
    return proc


def start_node(exe: str, *params: str):
    """A console-script node of this venv with its config/<exe>.yaml plus `-p` overrides,
    logged (start_logged)."""
    from repo_paths import REPO
    argv = [str(Path(sys.executable).parent / exe), '--ros-args', '--params-file',
            str(REPO / 'config' / f'{exe}.yaml')]
    for p in params:
        argv += ['-p', p]
    return start_logged(argv)


def output_of(proc) -> str:
    """What a start_logged child has printed so far."""
    return proc.log_path.read_text(errors='replace')


def stop_process(proc, timeout_s=5.0):
    """SIGINT, then SIGKILL after timeout_s; returns its output (logged or piped)."""
    import signal
    import subprocess
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    if getattr(proc, 'log_path', None) is not None:
        return output_of(proc)
    return proc.stdout.read() if proc.stdout else ''


def enable_motors(node, timeout_s=15.0, attempts=5):
    """Call /motor_driver/enable; retry when a reply late by a host stall made it refuse
    (the driver wants every motor heard within 100 ms). Returns the last response."""
    from std_srvs.srv import Trigger
    for _ in range(attempts):
        response = call(node, Trigger, '/motor_driver/enable', timeout_s=timeout_s)
        if response.success or 'has not answered' not in response.message:
            return response
        time.sleep(0.3)
    return response


def descendants_of(pid: int) -> list[int]:
    """Every process below pid (from /proc: each thread's children)."""
    out = []
    for task in Path(f'/proc/{pid}/task').iterdir():
        for child in map(int, (task / 'children').read_text().split()):
            out += [child, *descendants_of(child)]
    return out


def thread_scheduling(pid: int) -> dict:
    """{thread name: {(policy, priority), ...}} of a process, read from the kernel (a thread
    that ended meanwhile is left out)."""
    out: dict[str, set] = {}
    for task in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{task}/comm') as f:
                name = f.read().strip()
            tid = int(task)
            policy = (os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
        except OSError:
            continue
        out.setdefault(name, set()).add(policy)
    return out


def sockets_of(pids: list[int], protocols=('tcp', 'tcp6', 'udp', 'udp6')) -> list[tuple]:
    """(protocol, local 'HEXIP:HEXPORT', TCP state hex) of every socket the processes hold,
    read from /proc (their fds, then their network namespace's tables), not from the code."""
    inodes = set()
    for pid in pids:
        for fd in os.listdir(f'/proc/{pid}/fd'):
            try:
                target = os.readlink(f'/proc/{pid}/fd/{fd}')
            except OSError:
                continue
            if target.startswith('socket:['):
                inodes.add(target[8:-1])
    found = []
    for protocol in protocols:
        for row in Path(f'/proc/{pids[0]}/net/{protocol}').read_text().splitlines()[1:]:
            fields = row.split()
            if fields[9] in inodes:
                found.append((protocol, fields[1], fields[3]))
    return found


def messages_by_topic(bag) -> dict:
    """{topic: [(log ns, publish ns, decoded message)]}; decoded because CDR padding bytes
    are undefined (the same message can serialize to other bytes)."""
    from rclpy.serialization import deserialize_message

    from exo_teleop.bag.reader import read_messages
    from exo_teleop.nodes.recorder import message_class
    out, classes = {}, {}
    for m in read_messages(bag):
        if m.topic == '/diagnostics':  # wall-clock timing of the loop: differs run to run
            continue
        cls = classes.setdefault(m.type, message_class(m.type))
        out.setdefault(m.topic, []).append((m.log_time_ns, m.publish_time_ns,
                                            deserialize_message(m.data, cls)))
    return out


HOST_WORKLOAD_S = hostspeed.QUIET_S
host_workload_s, workload_now_s = hostspeed.workload_s, hostspeed.now_s


# a machine that runs the fixed workload more than this many times slower than when quiet
# does not give a session its cores: sessions that passed at 1.34x starved at 2.1-2.5x
# (test_outside_clients, test_ctl, test_three_hosts, test_delayed_contact)
WORKING_HOST_SLOWER = 1.5


def judged_on_a_working_host(check, what: str, before_s: float | None = None,
                             slower: float = WORKING_HOST_SLOWER) -> None:
    """Run `check` (its asserts); if one fails while the machine runs the fixed workload
    more than `slower` times slower than when quiet (now, or `before_s` measured before the
    run), skip with the failure and the figures: a machine that does not give the session
    its cores says nothing about the code."""
    try:
        check()
    except AssertionError as err:
        workload_s = max(workload_now_s(), before_s or 0.0)
        if workload_s <= slower * HOST_WORKLOAD_S:
            raise
        import pytest
        pytest.skip(f'{what} not judged: the machine ran the fixed workload in '
                    f'{workload_s * 1e3:.0f} ms against {HOST_WORKLOAD_S * 1e3:.0f} ms when '
                    f'quiet ({str(err).splitlines()[0][:300]})')
