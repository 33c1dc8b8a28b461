"""The operator-side client of a running session, one for the bringup and the benches (and,
through the bringup's socket, for `exo-teleop ctl`): a small rclpy node, spun in a thread of
its own, that counts the first joint states, keeps the newest diagnostics and the errors as
they begin, calls the nodes' services and sets their parameters. It offers tools/operator.py's
interface (diagnostics, trigger, set_bool, get, list, set)."""

import threading

from .operator import OperatorError, Session, Status


class DiagnosticsBook:
    """The newest Status of every name, and each ERROR as it began (no node: fed arrays)."""

    def __init__(self):
        self.errors = []  # 'node: status: message' of each ERROR diagnostic, as it began
        self._in_error = {}  # status name -> its message, while in ERROR
        self.latest = {}  # status name -> its newest Status
        self.lock = threading.Lock()

    def take(self, msg) -> None:
        """One DiagnosticArray. A status that enters ERROR, or changes its message while in
        it, is one new line; a latched fault repeated once a second is not (a status that
        leaves ERROR and comes back is)."""
        with self.lock:
            for status in msg.status:
                self.latest[status.name] = Status(status.level[0], status.message,
                                                  {v.key: v.value for v in status.values})
        for status in msg.status:
            if status.level != b'\x02':
                self._in_error.pop(status.name, None)
            elif self._in_error.get(status.name) != status.message:
                self._in_error[status.name] = status.message
                self.errors.append(f'{status.name}: {status.message}')

    def forget_errors(self) -> None:
        """From now on every status in ERROR is reported as new."""
        self.errors.clear()
        self._in_error.clear()


class Supervisor(Session):
    """A small rclpy node in a thread of its own. `name`: the node's; `init`: whether this
    client owns rclpy's context (False: the caller has initialized it). Subclasses add their
    own subscriptions to `self.node` and see every diagnostics array in `on_diagnostics`."""

    via = 'bringup'

    def __init__(self, name: str = 'bringup', init: bool = True):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState
        self.owns_context = init
        if init:
            rclpy.init(args=[name], signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name)
        from diagnostic_msgs.msg import DiagnosticArray
        # the first joint state and command only: a 1 kHz subscription from outside would
        # make the loop serialize and send every message to this process
        self.counts = {'/exo/joint_states': 0, '/exo/command': 0}
        self._first = {topic: self.node.create_subscription(
            JointState, topic, lambda msg, t=topic: self._count(t), 10)
            for topic in self.counts}
        self.book = DiagnosticsBook()
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                      200)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _count(self, topic: str) -> None:
        self.counts[topic] += 1
        subscription = self._first.pop(topic, None)
        if subscription is not None:
            self.node.destroy_subscription(subscription)

    def _on_diagnostics(self, msg) -> None:
        self.book.take(msg)
        self.on_diagnostics(msg)

    @property
    def errors(self) -> list[str]:
        """'node: status: message' of each ERROR diagnostic, as it began."""
        return self.book.errors

    @property
    def latest(self) -> dict:
        return self.book.latest

    def forget_errors(self) -> None:
        """From now on every status in ERROR is reported as new."""
        self.book.forget_errors()

    def _spin(self) -> None:
        from exo_teleop.nodes.common import spin_once
        while not self._stop.is_set() and spin_once(self.executor, 0.05):
            pass

    def on_diagnostics(self, msg) -> None:
        """Each /diagnostics array as it arrives (the executor's thread); a subclass's hook."""

    def diagnostics(self, seconds: float = 0.0) -> dict:
        """{status name: its newest Status}, waiting up to `seconds` for the first."""
        import time
        end = time.monotonic() + seconds
        while not self.latest and time.monotonic() < end:
            time.sleep(0.05)
        with self.book.lock:
            return dict(self.book.latest)

    def serve(self, path) -> bool:
        """Answer `exo-teleop ctl` on the Unix socket `path`, in a thread, until close();
        False when another bringup serves that path."""
        from .operator import listen, serve
        server = listen(path)
        if server is None:
            return False
        self._server = threading.Thread(target=serve, args=(self, server, path, self._stop),
                                        name='ctl-socket', daemon=True)
        self._server.start()
        return True

    def set_bool(self, service: str, value: bool, timeout_s: float = 5.0) -> tuple[bool, str]:
        from ..nodes.common import call_set_bool
        return call_set_bool(self.node, service, value, timeout_s)

    def get(self, node_name: str, names: list[str], timeout_s: float = 5.0) -> dict:
        """{name: value (None: not declared)}; OperatorError when the node does not answer."""
        from ..nodes.common import get_remote_parameters
        found = get_remote_parameters(self.node, node_name.lstrip('/'), names, timeout_s)
        if isinstance(found, str):
            raise OperatorError(found)
        return found

    def list(self, node_name: str, timeout_s: float = 5.0) -> dict:
        from ..nodes.common import list_remote_parameters
        names = list_remote_parameters(self.node, node_name.lstrip('/'), timeout_s)
        if isinstance(names, str):
            raise OperatorError(names)
        return self.get(node_name, names, timeout_s) if names else {}

    def set_raw(self, node_name: str, name: str, value, timeout_s: float = 5.0
                ) -> tuple[bool, str]:
        reason = self.set_parameter(node_name, name, value, timeout_s)
        return not reason, reason

    def set_parameters(self, node_name: str, values: dict, timeout_s: float = 5.0) -> list:
        """Several at once: [(successful, reason)] per parameter ([(False, why)] when the
        node does not answer)."""
        from ..nodes.common import set_remote_parameters
        results = set_remote_parameters(self.node, node_name.lstrip('/'), values, timeout_s)
        return [(False, results)] if isinstance(results, str) else results

    def trigger(self, service: str, timeout_s: float = 5.0) -> tuple[bool, str]:
        """Call a std_srvs/Trigger service; (success, message) (sent again once if no
        answer comes in half the time)."""
        from ..nodes.common import call_trigger
        return call_trigger(self.node, service, timeout_s, attempts=2)

    def set_parameter(self, node_name: str, name: str, value, timeout_s: float = 5.0) -> str:
        """Set one parameter of another node; '' on success, else the reason."""
        from ..nodes.common import set_remote_parameters
        results = set_remote_parameters(self.node, node_name, {name: value}, timeout_s)
        if isinstance(results, str):
            return results
        successful, reason = results[0]
        return '' if successful else reason

    def close(self) -> None:
        import rclpy
        self._stop.set()
        self._thread.join(timeout=2.0)
        server = getattr(self, '_server', None)
        if server is not None:
            server.join(timeout=2.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        if self.owns_context and rclpy.ok():
            rclpy.shutdown()


# -- run ------------------------------------------------------------------------------------
