"""`exo-teleop ctl`: operate a running session from the command line (no `ros2` needed).

  status                      one screen: motors, controller mode, admittance, loop, diagnostics
  enable | disable            the motors (/motor_driver/enable, /motor_driver/disable)
  mode zero|pd|pd_mo|rbf      the controller's mode (its `mode` parameter)
  admittance on|off           /admittance/enable, /admittance/disable
  clutch on|off               /teleop_bridge/clutch (on = engaged)
  bias                        /ft_sensor/bias (tare both sensors)
  zero                        /motor_driver/zero: each motor's zero here (refused while enabled)
  jog JOINT --torque T --for S  T [N m] on joint JOINT (1-4 or its name) for S s (at most 2),
                              added to the controller's output; refused above the driver's
                              torque limit; prints the motion it caused
  param list NODE             every parameter and its value
  param get NODE NAME
  param set NODE NAME VALUE   VALUE as YAML (0.5, [1, 2], true, text); the node's own refusal
                              reason is printed

Host-local like the graph (nodes/dds_scope.py), on ROS_DOMAIN_ID. Exit code 0 on success, 1
when the session refused (the reason is printed), 2 on bad input, a missing node or no answer
within --timeout.
"""

import sys
import time

import yaml

from ..core.tables import JOINT_NAMES

MODES = ('zero', 'pd', 'pd_mo', 'rbf')
ON_OFF = ('on', 'off')
DIAGNOSTICS_ROUND_S = 3.0  # at most this long after the first diagnostics (each node: 1/s)
DIAGNOSTICS_MIN_ROUND_S = 1.1  # after the first: one period of every node's diagnostics (1 s)


class CtlError(ValueError):
    """Bad input, a missing node or no answer: one line, exit code 2."""


def add_parser(sub, name: str) -> None:
    p = sub.add_parser(name, help='operate a running session (status, enable, mode, param...)',
                       description=__doc__.split('\n\n')[0])
    p.add_argument('--timeout', type=float, default=5.0,
                   help='seconds to wait for a node or an answer (default 5)')
    p.add_argument('action', choices=('status', 'enable', 'disable', 'mode', 'admittance',
                                      'clutch', 'bias', 'zero', 'jog', 'param'))
    p.add_argument('args', nargs='*', help='the action\'s arguments (see above)')
    p.add_argument('--torque', type=float, help='jog: the torque [N m]')
    p.add_argument('--for', dest='for_s', type=float, help='jog: how long [s]')
    p.set_defaults(run=run)


class Session:
    """A short-lived rclpy node that talks to the session."""

    def __init__(self, timeout_s: float):
        import rclpy

        from ..nodes.common import start_host_local
        if start_host_local('ctl') is None:
            raise CtlError('cannot make this process host-local')
        rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.rclpy = rclpy
        self.node = rclpy.create_node('exo_teleop_ctl')
        self.timeout_s = timeout_s

    def close(self) -> None:
        self.node.destroy_node()
        if self.rclpy.ok():
            self.rclpy.shutdown()

    def _wait(self, future, what: str):
        from ..nodes.common import wait_for
        if not wait_for(future, self.timeout_s,
                        lambda: self.rclpy.spin_once(self.node, timeout_sec=0.05)):
            raise CtlError(f'{what}: no answer in {self.timeout_s:g} s')
        return future.result()

    def call(self, srv_type, service: str, request=None):
        client = self.node.create_client(srv_type, service)
        try:
            if not client.wait_for_service(timeout_sec=self.timeout_s):
                raise CtlError(f'{service}: no such service (is a session running, on '
                               'this ROS_DOMAIN_ID?)')
            return self._wait(client.call_async(request or srv_type.Request()), service)
        finally:
            self.node.destroy_client(client)

    def parameters(self, node_name: str):
        from rclpy.parameter_client import AsyncParameterClient
        client = AsyncParameterClient(self.node, node_name)
        if not client.wait_for_services(timeout_sec=self.timeout_s):
            raise CtlError(f'{node_name}: no such node (is a session running, on this '
                           'ROS_DOMAIN_ID?)')
        return client

    def get(self, node_name: str, names: list[str]) -> dict:
        from rclpy.parameter import parameter_value_to_python
        client = self.parameters(node_name)
        result = self._wait(client.get_parameters(names), f'{node_name} get_parameters')
        return {n: parameter_value_to_python(v) for n, v in zip(names, result.values,
                                                                  strict=True)}

    def list(self, node_name: str) -> dict:
        client = self.parameters(node_name)
        result = self._wait(client.list_parameters([], 0), f'{node_name} list_parameters')
        names = sorted(result.result.names)
        return self.get(node_name, names) if names else {}

    def set(self, node_name: str, name: str, value) -> tuple[bool, str]:
        from rclpy.parameter import Parameter
        current = self.get(node_name, [name])[name]
        if current is None:
            import difflib
            close = difflib.get_close_matches(name, list(self.list(node_name)), 1, cutoff=0.5)
            hint = f'; did you mean {close[0]}?' if close else ''
            raise CtlError(f'{node_name}: no parameter {name!r}{hint}')
        value = coerce(name, value, current)
        client = self.parameters(node_name)
        result = self._wait(client.set_parameters([Parameter(name, value=value)]),
                            f'{node_name} set_parameters')
        r = result.results[0]
        return r.successful, r.reason

    def diagnostics(self, seconds: float, round_s: float = DIAGNOSTICS_ROUND_S) -> dict:
        """The newest status of every name seen on /diagnostics: waits up to `seconds` for
        the first message, then at least one diagnostics period (every node publishes once a
        second) and until every node that publishes /diagnostics has been heard (a status
        name starts with its node's name; the broadcaster names the loop's nodes it publishes
        for), at most `round_s` more: every node is heard however long discovery took on a
        loaded host, and the first message heard may be any node's."""
        from diagnostic_msgs.msg import DiagnosticArray

        from ..nodes.broadcast import DIAGNOSTICS_OF, STATUS_NAME
        latest, heard, carried = {}, set(), set()

        def on_msg(msg):
            for st in msg.status:
                latest[st.name] = st
                heard.add(st.name.partition(':')[0])
                if st.name == STATUS_NAME:  # the loop's nodes publish through it
                    carried.update(v.value for v in st.values if v.key == DIAGNOSTICS_OF)
        sub = self.node.create_subscription(DiagnosticArray, '/diagnostics', on_msg, 100)
        end = time.monotonic() + seconds
        first_s = None
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
            now = time.monotonic()
            if latest and first_s is None:
                first_s, end = now, now + round_s
            expected = self._diagnostics_publishers() | {
                name for names in carried for name in names.split(',') if name}
            if first_s is not None and now - first_s >= DIAGNOSTICS_MIN_ROUND_S and \
                    expected <= heard:
                break
        self.node.destroy_subscription(sub)
        return latest

    def _diagnostics_publishers(self) -> frozenset:
        """The names of the nodes that publish /diagnostics, as discovered so far."""
        return frozenset(info.node_name for info in
                         self.node.get_publishers_info_by_topic('/diagnostics')
                         if info.node_name != self.node.get_name())


def coerce(name: str, value, current):
    """`value` in the type of the parameter's current value (an int for a double parameter
    becomes a float; a list of ints for a double array, floats); else CtlError."""
    if isinstance(current, bool) or isinstance(value, bool):
        if not (isinstance(current, bool) and isinstance(value, bool)):
            raise CtlError(f'{name}: expected {type(current).__name__}, got {value!r}')
        return value
    if isinstance(current, float) and isinstance(value, int):
        return float(value)
    if isinstance(current, list) and isinstance(value, list):
        if current and isinstance(current[0], float):
            return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                    for v in value]
        return value
    if type(current) is not type(value):
        raise CtlError(f'{name}: expected {type(current).__name__}, got {value!r}')
    return value


def parse_value(text: str):
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise CtlError(f'VALUE {text!r}: not YAML ({err})') from None


def need(args: list[str], count: int, usage: str) -> list[str]:
    if len(args) != count:
        raise CtlError(f'usage: exo-teleop ctl {usage}')
    return args


def trigger(session: Session, service: str) -> int:
    from std_srvs.srv import Trigger
    result = session.call(Trigger, service)
    print(f'{service}: {"ok" if result.success else "refused"}: {result.message}')
    return 0 if result.success else 1


def status(session: Session) -> int:
    seen = session.diagnostics(session.timeout_s)
    if not seen:
        raise CtlError('no session: nothing on /diagnostics (is a session running, on this '
                       'ROS_DOMAIN_ID?)')
    levels = {b'\x00': 'OK', b'\x01': 'WARN', b'\x02': 'ERROR', b'\x03': 'STALE'}
    motors = [seen[f'motor_driver: {joint}'] for joint in JOINT_NAMES
              if f'motor_driver: {joint}' in seen]
    values = {name: {v.key: v.value for v in st.values} for name, st in seen.items()}
    lines = []
    if motors:
        states = sorted({st.message for st in motors})
        lines.append(f'motors      {", ".join(states)}')
    control = values.get('controller: control')
    if control:
        lines.append(f'controller  mode {control.get("mode", "?")}: '
                     f'{seen["controller: control"].message}')
    model = values.get('admittance: model')
    if model:
        lines.append(f'admittance  {"on" if model.get("enabled") == "True" else "off"}')
    loop = values.get('rt_loop: loop')
    if loop:
        lines.append(f'loop        {float(loop.get("rate_hz", "nan")):.0f} Hz, state age p99 '
                     f'{float(loop.get("state_age_p99_ms", "nan")):.2f} ms, '
                     f'{loop.get("scheduling", "?")}')
    link = values.get('teleop_bridge: link')
    if link:
        from .link_lines import describe
        lines.extend(describe(seen['teleop_bridge: link'].message, link))
    lines.append('')
    lines.append('diagnostics (newest per name):')
    for name in sorted(seen):
        st = seen[name]
        lines.append(f'  {levels.get(st.level, "?"):5} {name}: {st.message}')
    print('\n'.join(lines))
    return 0


def param(session: Session, args: list[str]) -> int:
    if not args or args[0] not in ('list', 'get', 'set'):
        raise CtlError('usage: exo-teleop ctl param list NODE | get NODE NAME | '
                       'set NODE NAME VALUE')
    verb, rest = args[0], args[1:]
    if verb == 'list':
        (node,) = need(rest, 1, 'param list NODE')
        for name, value in session.list(node).items():
            print(f'{name}: {value!r}')
        return 0
    if verb == 'get':
        node, name = need(rest, 2, 'param get NODE NAME')
        value = session.get(node, [name])[name]
        if value is None:
            raise CtlError(f'{node}: no parameter {name!r}')
        print(f'{name}: {value!r}')
        return 0
    node, name, text = need(rest, 3, 'param set NODE NAME VALUE')
    ok, reason = session.set(node, name, parse_value(text))
    print(f'{node}.{name}: {"set" if ok else "refused: " + reason}')
    return 0 if ok else 1


def dispatch(session: Session, action: str, args: list[str]) -> int:
    from std_srvs.srv import SetBool
    if action == 'status':
        need(args, 0, 'status')
        return status(session)
    if action in ('enable', 'disable'):
        need(args, 0, action)
        return trigger(session, f'/motor_driver/{action}')
    if action == 'bias':
        need(args, 0, 'bias')
        return trigger(session, '/ft_sensor/bias')
    if action == 'zero':
        need(args, 0, 'zero')
        return trigger(session, '/motor_driver/zero')
    if action == 'mode':
        (mode,) = need(args, 1, f'mode {"|".join(MODES)}')
        if mode not in MODES:
            raise CtlError(f'mode: must be one of {MODES}, got {mode!r}')
        ok, reason = session.set('controller', 'mode', mode)
        print(f'controller mode: {mode if ok else "refused: " + reason}')
        return 0 if ok else 1
    if action == 'admittance':
        (state,) = need(args, 1, 'admittance on|off')
        if state not in ON_OFF:
            raise CtlError(f'admittance: on or off, got {state!r}')
        return trigger(session, f'/admittance/{"enable" if state == "on" else "disable"}')
    if action == 'clutch':
        (state,) = need(args, 1, 'clutch on|off')
        if state not in ON_OFF:
            raise CtlError(f'clutch: on or off, got {state!r}')
        result = session.call(SetBool, '/teleop_bridge/clutch',
                              SetBool.Request(data=state == 'on'))
        print(f'/teleop_bridge/clutch: {result.message}')
        return 0 if result.success else 1
    return param(session, args)


ARITY = {'status': (0, 'status'), 'enable': (0, 'enable'), 'disable': (0, 'disable'),
         'bias': (0, 'bias'), 'zero': (0, 'zero'), 'mode': (1, f'mode {"|".join(MODES)}'),
         'admittance': (1, 'admittance on|off'), 'clutch': (1, 'clutch on|off')}
PARAM_ARITY = {'list': 1, 'get': 2, 'set': 3}


def check_input(action: str, args: list[str]) -> None:
    """Refuse bad input before anything talks to DDS (CtlError, one line)."""
    if action == 'param':
        if not args or args[0] not in PARAM_ARITY or len(args) - 1 != PARAM_ARITY[args[0]]:
            raise CtlError('usage: exo-teleop ctl param list NODE | get NODE NAME | '
                           'set NODE NAME VALUE')
        if args[0] in ('get', 'set'):
            from .interfaces import declared, unknown_name
            if reason := unknown_name(args[1].lstrip('/'), args[2], declared()):
                raise CtlError(f'param {args[0]}: {reason}')
        if args[0] == 'set':
            parse_value(args[3])
        return
    count, usage = ARITY[action]
    need(args, count, usage)
    if action == 'mode' and args[0] not in MODES:
        raise CtlError(f'mode: must be one of {MODES}, got {args[0]!r}')
    if action in ('admittance', 'clutch') and args[0] not in ON_OFF:
        raise CtlError(f'{action}: on or off, got {args[0]!r}')


def run(args) -> int:
    if not args.timeout > 0:
        raise ValueError(f'--timeout: must be > 0, got {args.timeout}')
    session = None
    try:
        if args.action == 'jog':
            from .ctl_jog import check_jog, jog
            try:
                joint, torque_nm, for_s = check_jog(list(args.args), args.torque, args.for_s)
            except ValueError as err:
                raise CtlError(str(err)) from None
            session = Session(args.timeout)
            return jog(session, joint, torque_nm, for_s)
        check_input(args.action, list(args.args))
        session = Session(args.timeout)
        return dispatch(session, args.action, list(args.args))
    except CtlError as err:
        sys.stderr.write(f'exo-teleop ctl: error: {err}\n')
        return 2
    finally:
        if session is not None:
            session.close()
