"""The bringup's client of its session: a small rclpy node that counts joint states, keeps
the newest diagnostics, calls the nodes' services and sets their parameters; it also answers
`exo-teleop ctl` on the session's socket (tools/operator.py)."""

import threading

from .operator import Status


class Supervisor:
    """A small rclpy node: waits for joint states, calls services, sets parameters."""

    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState
        rclpy.init(args=['bringup'], signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('bringup')
        from diagnostic_msgs.msg import DiagnosticArray
        # the first joint state and command only: a 1 kHz subscription from outside would
        # make the loop serialize and send every message to this process
        self.counts = {'/exo/joint_states': 0, '/exo/command': 0}
        self._first = {topic: self.node.create_subscription(
            JointState, topic, lambda msg, t=topic: self._count(t), 10)
            for topic in self.counts}
        self.errors = []  # 'node: status: message' of each ERROR diagnostic, as it began
        self._in_error = {}  # status name -> its message, while in ERROR
        self.latest = {}  # status name -> its newest Status
        self._latest_lock = threading.Lock()
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                      50)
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
        """A status that enters ERROR, or changes its message while in it, is one new line;
        a latched fault repeated once a second is not (a status that leaves ERROR and comes
        back is)."""
        with self._latest_lock:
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

    def _spin(self) -> None:
        from exo_teleop.nodes.common import spin_once
        while not self._stop.is_set() and spin_once(self.executor, 0.05):
            pass

    def diagnostics(self) -> dict:
        """{status name: its newest Status}."""
        with self._latest_lock:
            return dict(self.latest)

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

    def get_parameters(self, node_name: str, names: list[str], timeout_s: float = 5.0):
        from ..nodes.common import get_remote_parameters
        from .operator import OperatorError
        found = get_remote_parameters(self.node, node_name.lstrip('/'), names, timeout_s)
        if isinstance(found, str):
            raise OperatorError(found)
        return found

    def list_parameters(self, node_name: str, timeout_s: float = 5.0) -> dict:
        from ..nodes.common import list_remote_parameters
        from .operator import OperatorError
        names = list_remote_parameters(self.node, node_name.lstrip('/'), timeout_s)
        if isinstance(names, str):
            raise OperatorError(names)
        return self.get_parameters(node_name, names, timeout_s) if names else {}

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
        self.node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


# -- run ------------------------------------------------------------------------------------
