"""`DdsSession`: the operator's session through a short-lived rclpy node of its own (nodes run
with `ros2 run`, or no bringup socket): tools/operator.py's interface."""

import time

from .operator import (
    DIAGNOSTICS_ROUND_S,
    DIAGNOSTICS_SETTLE_S,
    BringupSession,
    OperatorError,
    Session,
    Status,
    socket_path,
)


class DdsSession(Session):
    """A client-only rclpy node (no parameter or type services, no /rosout: fewer entities
    to create and for the session to discover)."""

    via = 'dds'

    def __init__(self, timeout_s: float):
        import rclpy
        from rclpy.parameter import Parameter

        from ..nodes.dds_scope import start_host_local
        if start_host_local('ctl') is None:
            raise OperatorError('cannot make this process host-local')
        rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.rclpy = rclpy
        self.node = rclpy.create_node(
            'exo_teleop_ctl', start_parameter_services=False, enable_rosout=False,
            parameter_overrides=[Parameter('start_type_description_service', value=False)])
        self.timeout_s = timeout_s

    def close(self) -> None:
        self.node.destroy_node()
        if self.rclpy.ok():
            self.rclpy.shutdown()

    def spin(self) -> None:
        self.rclpy.spin_once(self.node, timeout_sec=0.05)

    @staticmethod
    def _answer(result):
        """The response, or OperatorError with why none came."""
        if isinstance(result, str):
            hint = ' (is a session running, on this ROS_DOMAIN_ID?)' \
                if result.endswith('not available') else ''
            raise OperatorError(result + hint)
        return result

    def trigger(self, service: str) -> tuple[bool, str]:
        return self._std(service, None)

    def set_bool(self, service: str, value: bool) -> tuple[bool, str]:
        return self._std(service, value)

    def _std(self, service: str, value: bool | None) -> tuple[bool, str]:
        """(success, message) of a Trigger (value None) or SetBool call; OperatorError if
        none came."""
        from ..nodes.common import std_call
        response = self._answer(std_call(self.node, service, value, self.timeout_s,
                                         spin=self.spin))
        return response.success, response.message

    def get(self, node_name: str, names: list[str]) -> dict:
        from ..nodes.common import get_remote_parameters
        return self._answer(get_remote_parameters(self.node, node_name.lstrip('/'), names,
                                                  self.timeout_s, spin=self.spin))

    def list(self, node_name: str) -> dict:
        from ..nodes.common import list_remote_parameters
        names = self._answer(list_remote_parameters(self.node, node_name.lstrip('/'),
                                                    self.timeout_s, spin=self.spin))
        return self.get(node_name, names) if names else {}

    def set_raw(self, node_name: str, name: str, value) -> tuple[bool, str]:
        from ..nodes.common import set_remote_parameters
        results = self._answer(set_remote_parameters(self.node, node_name.lstrip('/'),
                                                     {name: value}, self.timeout_s,
                                                     spin=self.spin))
        return results[0]

    def diagnostics(self, seconds: float, round_s: float = DIAGNOSTICS_ROUND_S) -> dict:
        """{name: Status} of every name seen on /diagnostics. Every publisher keeps its
        newest arrays for a late subscriber (nodes/broadcast.diagnostics_qos), so each one
        delivers as soon as it is discovered: waits up to `seconds` for the first message,
        then until every node that publishes /diagnostics has been heard (a status name
        starts with its node's name; the broadcaster names the loop's nodes it publishes
        for) and the graph has shown nothing new for DIAGNOSTICS_SETTLE_S, at most `round_s`
        more."""
        from diagnostic_msgs.msg import DiagnosticArray

        from ..nodes.broadcast import DIAGNOSTICS_OF, STATUS_NAME, diagnostics_qos
        latest, heard, carried = {}, set(), set()

        def on_msg(msg):
            for st in msg.status:
                latest[st.name] = Status(st.level[0] if isinstance(st.level, bytes)
                                         else int(st.level), st.message,
                                         {v.key: v.value for v in st.values})
                heard.add(st.name.partition(':')[0])
                if st.name == STATUS_NAME:  # the loop's nodes publish through it
                    carried.update(v.value for v in st.values if v.key == DIAGNOSTICS_OF)
        qos = diagnostics_qos()
        qos.depth = 100
        sub = self.node.create_subscription(DiagnosticArray, '/diagnostics', on_msg, qos)
        end = time.monotonic() + seconds
        first_s, seen, changed_s = None, None, time.monotonic()
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.02)
            now = time.monotonic()
            if latest and first_s is None:
                first_s, end = now, now + round_s
            expected = self._diagnostics_publishers() | {
                name for names in carried for name in names.split(',') if name}
            graph = (expected, frozenset(heard), len(self.node.get_node_names()))
            if graph != seen:
                seen, changed_s = graph, now
            if first_s is not None and expected <= heard and \
                    now - changed_s >= DIAGNOSTICS_SETTLE_S:
                break
        self.node.destroy_subscription(sub)
        return latest

    def _diagnostics_publishers(self) -> frozenset:
        """The names of the nodes that publish /diagnostics, as discovered so far."""
        return frozenset(info.node_name for info in
                         self.node.get_publishers_info_by_topic('/diagnostics')
                         if info.node_name != self.node.get_name())


def open_session(timeout_s: float, via: str = 'auto'):
    """The bringup's session when its socket answers (via auto or bringup), else DDS."""
    if via not in ('auto', 'bringup', 'dds'):
        raise OperatorError(f'--via: auto, bringup or dds, got {via!r}')
    if via != 'dds':
        path = socket_path()
        try:
            return BringupSession(path, timeout_s)
        except (OSError, ValueError) as err:
            if via == 'bringup':
                raise OperatorError(f'no bringup on {path} ({err})') from None
    return DdsSession(timeout_s)
