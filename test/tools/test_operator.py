"""The operator's socket to the bringup (tools/operator.py): what a request gets, who may
open it, and that a second bringup never takes the first one's."""

import os
import stat
import threading

import pytest

from exo_teleop.tools.operator import (
    BringupSession,
    OperatorError,
    Status,
    listen,
    serve,
    socket_path,
)


class FakeSupervisor:
    """What the bringup's client answers with, and what it was asked."""

    def __init__(self):
        self.latest = {'motor_driver: elbow': Status(0, 'enabled', {'q_rad': '0.5'})}
        self.asked = []

    def diagnostics(self, seconds=0.0):
        return dict(self.latest)

    def trigger(self, service, timeout_s):
        self.asked.append(('trigger', service))
        return (service == '/motor_driver/disable', 'motors out of motor mode')

    def set_bool(self, service, value, timeout_s):
        self.asked.append(('set_bool', service, value))
        return (True, f'engaged: {value}')

    def get(self, node, names, timeout_s):
        if node != 'controller':
            raise OperatorError(f'/{node}/get_parameters: not available')
        return {n: {'mode': 'pd_mo', 'kp_nm_rad': [40.0] * 4}.get(n) for n in names}

    def list(self, node, timeout_s):
        return {'mode': 'pd_mo', 'kp_nm_rad': [40.0] * 4}

    def set_raw(self, node, name, value, timeout_s):
        self.asked.append(('set', node, name, value))
        return (True, '') if name == 'mode' else (False, 'refused: read-only')


@pytest.fixture
def served(tmp_path):
    path = tmp_path / 'exo' / 'ctl.sock'
    fake, stop = FakeSupervisor(), threading.Event()
    server = listen(path)
    thread = threading.Thread(target=serve, args=(fake, server, path, stop), daemon=True)
    thread.start()
    yield fake, path
    stop.set()
    thread.join(timeout=5.0)


def test_each_request_gets_the_supervisors_answer(served):
    fake, path = served
    s = BringupSession(path, timeout_s=2.0)
    assert s.diagnostics(1.0) == {'motor_driver: elbow': Status(0, 'enabled',
                                                                {'q_rad': '0.5'})}
    assert s.trigger('/motor_driver/disable') == (True, 'motors out of motor mode')
    assert s.set_bool('/teleop_bridge/clutch', False) == (True, 'engaged: False')
    assert s.get('controller', ['mode']) == {'mode': 'pd_mo'}
    assert s.set('controller', 'kp_nm_rad', [50, 50, 50, 50]) == (False, 'refused: read-only')
    assert ('set', 'controller', 'kp_nm_rad', [50.0] * 4) in fake.asked  # ints -> floats
    with pytest.raises(OperatorError, match='mode: expected str'):
        s.set('controller', 'mode', 3)
    with pytest.raises(OperatorError, match='/recorder/get_parameters: not available'):
        s.get('recorder', ['output'])


def test_only_this_user_can_open_it_and_a_live_one_is_never_taken(served):
    fake, path = served
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert listen(path) is None  # a second bringup on the same domain and namespace
    assert BringupSession(path, 1.0).trigger('/motor_driver/disable')[0]


def test_a_request_that_fails_in_the_bringup_gets_why_and_a_closed_socket_says_so(served,
                                                                                  tmp_path):
    fake, path = served

    def broken(service, timeout_s):
        raise RuntimeError('the client was destroyed')
    fake.trigger = broken
    with pytest.raises(OperatorError, match="'trigger' failed in the bringup: RuntimeError: "
                                            'the client was destroyed'):
        BringupSession(path, 1.0).trigger('/motor_driver/enable')
    assert BringupSession(path, 1.0).set_bool('/teleop_bridge/clutch', True) == \
        (True, 'engaged: True')  # and the server still answers
    # a server that reads the request and closes without a word
    import socket
    mute_path = tmp_path / 'mute.sock'
    mute = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    mute.bind(str(mute_path))
    mute.listen(4)

    def hang_up():
        for _ in range(2):  # the session's ping, then the trigger
            conn, _ = mute.accept()
            with conn:
                request = conn.recv(65536)
                if b'"ping"' in request:
                    conn.sendall(b'{"result": "pong"}\n')
    threading.Thread(target=hang_up, daemon=True).start()
    with pytest.raises(OperatorError, match="closed the connection without an answer to "
                                            "'trigger'"):
        BringupSession(mute_path, 1.0).trigger('/motor_driver/enable')
    mute.close()


def test_a_client_slow_to_send_its_request_is_still_answered(served):
    """A ctl at normal scheduling can be starved between its connect and its request beside
    a real-time session: the bringup waits for it as long as a client waits for its answer."""
    import json
    import socket
    import time
    _, path = served
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.connect(str(path))
        time.sleep(6.0)  # longer than the 5 s the bringup once waited
        s.sendall(json.dumps({'op': 'trigger', 'service': '/motor_driver/disable'}).encode()
                  + b'\n')
        s.settimeout(10.0)
        assert json.loads(s.recv(65536)) == {'result': [True, 'motors out of motor mode']}


def test_a_stale_socket_is_replaced(tmp_path):
    path = tmp_path / 'exo' / 'ctl.sock'
    server = listen(path)
    server.close()  # a bringup killed with SIGKILL leaves the file behind
    assert path.exists()
    again = listen(path)
    assert again is not None
    again.close()


def test_the_path_is_per_user_domain_and_network_namespace(monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', '17')
    path = socket_path()
    assert path.name == f'ctl_{os.stat("/proc/self/ns/net").st_ino}_17.sock'
    assert path.parent.name == f'exo_teleop_{os.getuid()}'
    assert socket_path('18') != path
