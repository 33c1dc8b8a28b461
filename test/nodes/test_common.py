"""nodes/common.py helpers that talk to other nodes, and run_node's shutdown."""

import subprocess
import sys

import pytest
import rclpy
from ros_helpers import Graph

from exo_teleop.nodes.common import call_trigger, set_remote_parameters, wait_for

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone


def test_set_remote_parameters_sets_answers_and_leaves_no_client(ros):
    target = rclpy.create_node('target_node')
    target.declare_parameter('gain', 1.0)
    caller = rclpy.create_node('caller_node')
    graph = Graph(target, caller)
    try:
        for value in (2.5, 3.5, 4.5):  # repeated, as a fault campaign does
            assert set_remote_parameters(caller, 'target_node', {'gain': value}) == \
                [(True, '')]
            assert target.get_parameter('gain').value == value
        results = set_remote_parameters(caller, 'target_node', {'gain': 'text'})
        assert len(results) == 1 and results[0][0] is False  # wrong type, refused by rclpy
        assert list(caller.clients) == []  # nothing left behind (AsyncParameterClient: 6 each)
        missing = set_remote_parameters(caller, 'no_such_node', {'gain': 1.0}, timeout_s=0.3)
        assert isinstance(missing, str) and 'no_such_node' in missing
    finally:
        graph.close()


def test_call_trigger_returns_the_answer_and_leaves_no_client(ros):
    from std_srvs.srv import Trigger
    target = rclpy.create_node('trigger_target')
    calls = []

    def on_call(request, response):
        calls.append(1)
        response.success, response.message = len(calls) % 2 == 1, f'call {len(calls)}'
        return response

    target.create_service(Trigger, '~/go', on_call)
    caller = rclpy.create_node('trigger_caller')
    graph = Graph(target, caller)
    try:
        assert call_trigger(caller, '/trigger_target/go', attempts=2) == (True, 'call 1')
        assert call_trigger(caller, '/trigger_target/go') == (False, 'call 2')
        assert list(caller.clients) == []
        assert call_trigger(caller, '/nobody/go', timeout_s=0.3) == \
            (False, '/nobody/go: not available')
        assert len(calls) == 2  # one request per answered call
    finally:
        graph.close()


def test_wait_for_spins_until_done_and_gives_up_after_the_timeout():
    import time

    class Future:
        def __init__(self, done_after: int):
            self.looks, self.done_after = 0, done_after

        def done(self):
            return self.looks >= self.done_after

    future = Future(3)
    spins = []

    def spin():
        spins.append(1)
        future.looks += 1

    assert wait_for(future, 5.0, spin) is True and len(spins) == 3
    start = time.monotonic()
    assert wait_for(Future(10**9), 0.2) is False  # sleeps 10 ms between looks
    assert 0.2 <= time.monotonic() - start < 5.0


SIGTERM_AT_START = r'''
import os, signal, sys, time
from rclpy.node import Node
from exo_teleop.nodes.common import run_node

class Starting(Node):
    NAME = 'starting_node'

    def __init__(self):
        super().__init__(self.NAME)
        os.kill(os.getpid(), signal.SIGTERM)  # a stop that comes while the node starts
        time.sleep(0.3)  # rclpy's handler shuts the context down meanwhile

    def close(self):
        print('closed', flush=True)

code = run_node(Starting)
print('exit', code, flush=True)
sys.exit(code)
'''


def test_a_sigterm_while_a_node_starts_stops_it_cleanly():
    """The signal shuts rclpy's context down before run_node declares `executor`; that
    declaration then fails, and run_node still closes the node and exits 0 (it exited 1 with
    a traceback: a recorder SIGTERMed as it started lost its bag's close)."""
    out = subprocess.run([sys.executable, '-c', SIGTERM_AT_START], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.split() == ['closed', 'exit', '0'], out.stdout + out.stderr
    assert 'Traceback' not in out.stderr, out.stderr
