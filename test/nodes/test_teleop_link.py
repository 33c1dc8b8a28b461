"""teleop_link's lifetime: it ends when its bridge goes silent, and when its bridge dies."""

import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from exo_teleop.nodes import link_datagrams
from exo_teleop.nodes.dds_scope import remote_env

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone


def link_env() -> dict:
    domain = int(os.environ['ROS_DOMAIN_ID']) % 200 + 1
    return remote_env(os.environ, domain, 'LOCALHOST', '', '')


def gone_within(pid: int, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not os.path.exists(f'/proc/{pid}') or \
                open(f'/proc/{pid}/stat').read().split(') ')[1].startswith('Z'):
            return True
        time.sleep(0.05)
    return False


def test_the_link_exits_when_its_bridge_stops_answering():
    """A bridge that never answers the hellos: the link says hello, then exits after
    BRIDGE_SILENT_EXIT_S (5 s) of silence."""
    bridge = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    bridge.bind(('127.0.0.1', 0))
    bridge.settimeout(15.0)
    child = subprocess.Popen([sys.executable, '-m', 'exo_teleop.nodes.teleop_link',
                              '--bridge-port', str(bridge.getsockname()[1])], env=link_env())
    try:
        datagram, _ = bridge.recvfrom(100)
        assert link_datagrams.decode(datagram) == (link_datagrams.HELLO, b'')
        heard = time.monotonic()
        assert child.wait(timeout=link_datagrams.BRIDGE_SILENT_EXIT_S + 15.0) == 0
        assert time.monotonic() - heard >= link_datagrams.BRIDGE_SILENT_EXIT_S - 1.0
    finally:
        if child.poll() is None:
            child.kill()
        bridge.close()


BRIDGE = """
import os, sys, time
from exo_teleop.nodes import link_datagrams
from exo_teleop.nodes.common import die_with_parent
from exo_teleop.nodes.dds_scope import remote_env
end = link_datagrams.LinkEnd()
domain = int(os.environ['ROS_DOMAIN_ID']) % 200 + 1
end.spawn(remote_env(os.environ, domain, 'LOCALHOST', '', ''),
          preexec_fn=die_with_parent(os.getpid()))
print(end.child.pid, flush=True)
while True:  # answer the hellos: the link has no reason to leave on its own
    end.drain(time.monotonic())
    time.sleep(0.05)
"""


def test_the_link_dies_with_its_bridge_however_the_bridge_dies():
    bridge = subprocess.Popen([sys.executable, '-c', BRIDGE], stdout=subprocess.PIPE,
                              text=True)
    link_pid = int(bridge.stdout.readline())
    time.sleep(3.0)  # the link is up and spinning its executor
    assert not gone_within(link_pid, 0.1)
    bridge.send_signal(signal.SIGKILL)
    bridge.wait(timeout=10)
    assert gone_within(link_pid, 5.0), 'the link outlived its bridge'
