"""A bringup that finds the mock's ports taken names the process that holds them."""

import os
import socket
import subprocess
import sys

import pytest

from exo_teleop.tools.ports import port_holder, taken

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone


def test_the_holder_of_a_port_is_found_in_proc():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp, \
            socket.socket(socket.AF_INET, socket.SOCK_STREAM) as tcp:
        udp.bind(('127.0.0.1', 0))
        tcp.bind(('127.0.0.1', 0))
        tcp.listen()
        for proto, sock in (('udp', udp), ('tcp', tcp)):
            port = sock.getsockname()[1]
            assert taken(proto, port)
            pid, command = port_holder(proto, port)
            assert pid == os.getpid() and 'python' in command
        free = udp.getsockname()[1]
    assert port_holder('udp', free) is None


def test_a_bringup_on_taken_ports_names_the_holder(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
        udp.bind(('127.0.0.1', 0))
        port = udp.getsockname()[1]
        out = subprocess.run([sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup',
                              '--duration', '1', '--log-dir', str(tmp_path),
                              '--set', f'mock_hardware.hand.port={port}'],
                             capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stdout + out.stderr
    assert f'127.0.0.1:{port}/udp is already taken by pid {os.getpid()}' in out.stderr, \
        out.stderr
    assert 'Traceback' not in out.stderr
