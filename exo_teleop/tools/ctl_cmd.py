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

from ..core.names import JOINT_NAMES
from .operator import OperatorError as CtlError  # bad input, a missing node or no answer
from .operator_dds import DdsSession as Session  # the session of tests and jog
from .operator_dds import open_session

MODES = ('zero', 'pd', 'pd_mo', 'rbf')
ON_OFF = ('on', 'off')


def add_parser(sub, name: str) -> None:
    p = sub.add_parser(name, help='operate a running session (status, enable, mode, param...)',
                       description=__doc__.split('\n\n')[0])
    p.add_argument('--timeout', type=float, default=5.0,
                   help='seconds to wait for a node or an answer (default 5)')
    p.add_argument('action', choices=('status', 'enable', 'disable', 'mode', 'admittance',
                                      'clutch', 'bias', 'zero', 'jog', 'param'))
    p.add_argument('args', nargs='*', help='the action\'s arguments (see above)')
    p.add_argument('--via', choices=('auto', 'bringup', 'dds'), default='auto',
                   help='through the bringup\'s socket when it answers (auto, the default), '
                        'or a DDS node of its own')
    p.add_argument('--torque', type=float, help='jog: the torque [N m]')
    p.add_argument('--for', dest='for_s', type=float, help='jog: how long [s]')
    p.set_defaults(run=run)


def parse_value(text: str):
    import yaml  # here: every other action starts without it (a person waits for ctl)
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise CtlError(f'VALUE {text!r}: not YAML ({err})') from None


def need(args: list[str], count: int, usage: str) -> list[str]:
    if len(args) != count:
        raise CtlError(f'usage: exo-teleop ctl {usage}')
    return args


def trigger(session, service: str) -> int:
    ok, message = session.trigger(service)
    print(f'{service}: {"ok" if ok else "refused"}: {message}')
    return 0 if ok else 1


def status(session) -> int:
    seen = session.diagnostics(session.timeout_s)
    if not seen:
        raise CtlError('no session: nothing on /diagnostics (is a session running, on this '
                       'ROS_DOMAIN_ID?)')
    levels = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
    motors = [seen[f'motor_driver: {joint}'] for joint in JOINT_NAMES
              if f'motor_driver: {joint}' in seen]
    values = {name: st.values for name, st in seen.items()}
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


def param(session, args: list[str]) -> int:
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


def dispatch(session, action: str, args: list[str]) -> int:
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
        ok, message = session.set_bool('/teleop_bridge/clutch', state == 'on')
        print(f'/teleop_bridge/clutch: {message}')
        return 0 if ok else 1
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
        session = open_session(args.timeout, args.via)
        return dispatch(session, args.action, list(args.args))
    except CtlError as err:
        sys.stderr.write(f'exo-teleop ctl: error: {err}\n')
        return 2
    finally:
        if session is not None:
            session.close()
