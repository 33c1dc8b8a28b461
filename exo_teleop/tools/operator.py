"""The operator's side of a running session, one interface for `exo-teleop ctl`, `link
status` and the bringup: the newest diagnostics, the nodes' Trigger and SetBool services,
their parameters.

Two ways in, the same answers:
- `BringupSession`: through the bringup's own client (tools/supervisor.py), on a Unix socket
  that only this user can open (`socket_path`). The bringup's node has discovered the graph
  and keeps the newest diagnostics of every node, so a command answers in a few hundred
  milliseconds even beside a 1 kHz session on two cores, and no new DDS participant joins
  the graph (each one costs every process of the session discovery work).
- `DdsSession` (tools/operator_dds.py): a short-lived rclpy node of its own (nodes run with
  `ros2 run`, no bringup).
`operator_dds.open_session` takes the bringup's when its socket answers, else DDS.
"""

import json
import os
import socket
import tempfile
from collections import namedtuple
from pathlib import Path

# level: 0 OK, 1 WARN, 2 ERROR, 3 STALE; values: {key: value}
Status = namedtuple('Status', 'level message values')
DIAGNOSTICS_ROUND_S = 3.0  # at most this long after the first diagnostics (each node: 1/s)
DIAGNOSTICS_SETTLE_S = 1.0  # no new publisher or node for this long: all of them discovered
SOCKET_TIMEOUT_S = 30.0  # a bringup answers well within this, whatever it waits for


class OperatorError(ValueError):
    """A missing node, service or answer: one line (ctl: exit code 2)."""


def socket_path(domain_id: str | None = None) -> Path:
    """The bringup's socket for the session on ROS_DOMAIN_ID in this network namespace (two
    namespaces of one host share /tmp, not their graphs), in a directory only this user can
    enter."""
    domain = os.environ.get('ROS_DOMAIN_ID', '0') if domain_id is None else domain_id
    try:
        netns = os.stat('/proc/self/ns/net').st_ino
    except OSError:
        netns = 0
    return Path(tempfile.gettempdir()) / f'exo_teleop_{os.getuid()}' / \
        f'ctl_{netns}_{domain}.sock'


def answers(path: Path) -> bool:
    """Whether a bringup serves `path` now."""
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(1.0)
            s.connect(str(path))
        return True
    except OSError:
        return False


def coerce(name: str, value, current):
    """`value` in the type of the parameter's current value (an int for a double parameter
    becomes a float; a list of ints for a double array, floats); else OperatorError."""
    if isinstance(current, bool) or isinstance(value, bool):
        if not (isinstance(current, bool) and isinstance(value, bool)):
            raise OperatorError(f'{name}: expected {type(current).__name__}, got {value!r}')
        return value
    if isinstance(current, float) and isinstance(value, int):
        return float(value)
    if isinstance(current, list) and isinstance(value, list):
        if current and isinstance(current[0], float):
            return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                    for v in value]
        return value
    if type(current) is not type(value):
        raise OperatorError(f'{name}: expected {type(current).__name__}, got {value!r}')
    return value


class Session:
    """What both ways share: set = get (the current type) + coerce + set."""

    def set(self, node_name: str, name: str, value) -> tuple[bool, str]:
        current = self.get(node_name, [name])[name]
        if current is None:
            import difflib
            close = difflib.get_close_matches(name, list(self.list(node_name)), 1, cutoff=0.5)
            hint = f'; did you mean {close[0]}?' if close else ''
            raise OperatorError(f'{node_name}: no parameter {name!r}{hint}')
        return self.set_raw(node_name, name, coerce(name, value, current))


# -- through the bringup ------------------------------------------------------------------
class BringupSession(Session):
    """The bringup's client, over its socket (one request per connection)."""

    via = 'bringup'

    def __init__(self, path: Path, timeout_s: float):
        self.path, self.timeout_s = path, timeout_s
        self.request({'op': 'ping'})

    def request(self, message: dict):
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(max(self.timeout_s, 1.0) + SOCKET_TIMEOUT_S)
            s.connect(str(self.path))
            s.sendall(json.dumps({**message, 'timeout_s': self.timeout_s}).encode() + b'\n')
            data = b''
            while not data.endswith(b'\n'):
                chunk = s.recv(65536)
                if not chunk:
                    break
                data += chunk
        if not data:
            raise OperatorError(f'the bringup on {self.path} closed the connection without '
                                f'an answer to {message["op"]!r}')
        reply = json.loads(data)
        if 'error' in reply:
            raise OperatorError(reply['error'])
        return reply.get('result')

    def _pair(self, message: dict) -> tuple[bool, str]:
        """(success, message) of a request that answers with one."""
        result = self.request(message)
        if not (isinstance(result, list) and len(result) == 2):
            raise OperatorError(f'the bringup answered {message["op"]!r} with {result!r}')
        return bool(result[0]), str(result[1])

    def close(self) -> None:
        pass

    def diagnostics(self, seconds: float) -> dict:
        found = self.request({'op': 'diagnostics', 'seconds': seconds})
        return {name: Status(*st) for name, st in found.items()}

    def trigger(self, service: str) -> tuple[bool, str]:
        return self._pair({'op': 'trigger', 'service': service})

    def set_bool(self, service: str, value: bool) -> tuple[bool, str]:
        return self._pair({'op': 'set_bool', 'service': service, 'value': value})

    def get(self, node_name: str, names: list[str]) -> dict:
        return self.request({'op': 'get', 'node': node_name, 'names': names})

    def list(self, node_name: str) -> dict:
        return self.request({'op': 'list', 'node': node_name})

    def set_raw(self, node_name: str, name: str, value) -> tuple[bool, str]:
        return self._pair({'op': 'set', 'node': node_name, 'name': name, 'value': value})


# -- the bringup's side ---------------------------------------------------------------------
def listen(path: Path):
    """The bound, listening socket at `path` (directory 0700, socket 0600); None when
    another bringup answers there (its session keeps it: ctl reaches this one by DDS)."""
    path.parent.mkdir(mode=0o700, exist_ok=True)
    os.chmod(path.parent, 0o700)
    if answers(path):
        return None
    path.unlink(missing_ok=True)  # a bringup that was killed left it
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(str(path))
    os.chmod(path, 0o600)
    server.listen(8)
    return server


def serve(supervisor, server, path: Path, stop) -> None:
    """Answer requests on `server` with the supervisor's node until `stop` is set (a thread
    of the bringup); then remove `path`."""
    with server:
        server.settimeout(0.2)
        try:
            while not stop.is_set():
                try:
                    conn, _ = server.accept()
                except TimeoutError:
                    continue
                with conn:
                    # a client's patience: one starved between its connect and its request
                    # (normal scheduling beside a real-time session) is still answered
                    conn.settimeout(SOCKET_TIMEOUT_S)
                    answer(supervisor, conn)
        finally:
            path.unlink(missing_ok=True)


def answer(supervisor, conn) -> None:
    data = b''
    try:
        while not data.endswith(b'\n'):
            chunk = conn.recv(65536)
            if not chunk:
                return
            data += chunk
        request = json.loads(data)
    except OSError:
        return  # the client went away
    except ValueError as err:
        request, reply = None, {'error': f'bad request ({err})'}
    if request is not None:
        try:
            reply = {'result': handle(supervisor, request)}
        except OperatorError as err:
            reply = {'error': str(err)}
        except (ValueError, KeyError, TypeError) as err:
            reply = {'error': f'bad request ({err})'}
        except Exception as err:  # noqa: BLE001 - the client gets why, not a closed socket
            op = request.get('op') if isinstance(request, dict) else None
            reply = {'error': f'{op!r} failed in the bringup: {type(err).__name__}: {err}'}
    try:
        conn.sendall(json.dumps(reply).encode() + b'\n')
    except OSError:
        pass


def handle(supervisor, request: dict):
    op, timeout_s = request['op'], float(request.get('timeout_s', 5.0))
    if op == 'ping':
        return 'pong'
    if op == 'diagnostics':
        seconds = min(float(request['seconds']), timeout_s)
        return {name: list(st) for name, st in supervisor.diagnostics(seconds).items()}
    if op == 'trigger':
        return supervisor.trigger(request['service'], timeout_s)
    if op == 'set_bool':
        return supervisor.set_bool(request['service'], bool(request['value']), timeout_s)
    if op == 'get':
        return supervisor.get(request['node'], list(request['names']), timeout_s)
    if op == 'list':
        return supervisor.list(request['node'], timeout_s)
    if op == 'set':
        return supervisor.set_raw(request['node'], request['name'], request['value'],
                                  timeout_s)
    raise OperatorError(f'unknown request {op!r}')
