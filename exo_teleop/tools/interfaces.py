"""The interface reference, generated from the nodes' own declarations: every node is built
(hardware-safe overrides: virtual CAN, ports chosen by the system, normal scheduling) and asked
for its parameters (type, default, unit, range, read-only), publishers, subscriptions and
services. Written to docs/interfaces.md (for people), exo_teleop/interfaces.json (what
`bringup --set`, `--config` and `ctl param set` check names against) and config/<node>.yaml
(every node's parameters at their defaults, each with its description: a parameter file to
start a node with, `--ros-args --params-file config/<node>.yaml`).

    python -m exo_teleop.tools.interfaces           # write both (make interfaces)
    python -m exo_teleop.tools.interfaces --check   # exit 1 if one differs from the code
"""

import argparse
import difflib
import json
import re
import sys
import tempfile
from pathlib import Path

from .interface_notes import FIELDS, NODE_ROLES, TOPICS

PACKAGE = Path(__file__).resolve().parents[1]
REGISTRY = PACKAGE / 'interfaces.json'
DOC = PACKAGE.parent / 'docs' / 'interfaces.md'
STANDARD_TOPICS = ('/parameter_events', '/rosout')  # every rclpy node's
RCLPY_PARAMETERS = ('use_sim_time', 'start_type_description_service')  # every node's
OWN_SERVICES = ('/describe_parameters', '/get_parameter_types', '/get_parameters',  # rclpy's
                '/list_parameters', '/set_parameters', '/set_parameters_atomically',
                '/get_type_description')
PARAMETER_TYPES = {1: 'bool', 2: 'int', 3: 'float', 4: 'string', 5: 'bytes', 6: 'bool[]',
                   7: 'int[]', 8: 'float[]', 9: 'string[]'}
UNIT = re.compile(r'\[([^\]]+)\]\s*$')


def declared() -> dict:
    """{node: {parameter: its declaration}} of every node (exo_teleop/interfaces.json,
    generated from the nodes by `make interfaces`)."""
    return json.loads(REGISTRY.read_text())


def unknown_name(node: str, param: str, nodes: dict) -> str:
    """'' if `node` declares `param`, else what is wrong, naming the closest declared name."""
    if node not in nodes:
        close = difflib.get_close_matches(node, list(nodes), 1)
        hint = f'; did you mean {close[0]}?' if close else ''
        return f'no node {node!r}{hint} (nodes: {", ".join(sorted(nodes))})'
    if param not in nodes[node]:
        close = difflib.get_close_matches(param, list(nodes[node]), 1, cutoff=0.5)
        hint = f'; did you mean {node}.{close[0]}?' if close else ''
        return f'{node} has no parameter {param!r}{hint}'
    return ''


def hardware_safe(name: str, tmp: Path) -> dict:
    """Overrides that let node `name` be built here without devices, sockets or privileges."""
    return {'motor_driver': {'can_interface': 'virtual', 'can_channel': 'interfaces'},
            'mock_hardware': {'can_interface': 'virtual', 'can_channel': 'interfaces_mock',
                              'elbow.port': 0, 'hand.port': 0, 'thread_priority': 0},
            'teleop_bridge': {'remote': 'graph'},
            'rt_loop': {'broadcast': False},
            'recorder': {'output': str(tmp / 'bag')}}.get(name, {})


# what a default depends on when it is not a constant of the code
DYNAMIC_DEFAULTS = {('recorder', 'output'): 'session_<start time>'}
def _plain(value):
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _parameter(node: str, name: str, descriptor, default) -> dict:
    entry = {'type': PARAMETER_TYPES.get(descriptor.type, 'unknown'),
             'default': DYNAMIC_DEFAULTS.get((node, name), _plain(default)),
             'description': descriptor.description, 'read_only': descriptor.read_only}
    unit = UNIT.search(descriptor.description)
    if unit:
        entry['unit'] = unit.group(1)
    for ranges in (descriptor.floating_point_range, descriptor.integer_range):
        for r in ranges:
            if abs(r.from_value) < 1e299 and abs(r.from_value) < 2 ** 61:
                entry['min'] = r.from_value
            if abs(r.to_value) < 1e299 and abs(r.to_value) < 2 ** 61:
                entry['max'] = r.to_value
    return entry


def _qos(profile) -> str:
    reliability = profile.reliability.name.lower().replace('_', ' ')
    durability = profile.durability.name.lower().replace('_', ' ')
    return f'{reliability}, depth {profile.depth}' + \
        (', transient local' if 'transient' in durability else '')


def _type_name(cls) -> str:
    module = cls.__module__.split('.')
    return f'{module[0]}/{module[1]}/{cls.__name__}'


def describe_node(name: str, node) -> dict:
    """One node's interfaces, from the rclpy objects it made."""
    names = sorted(node._parameters)
    descriptors = node.describe_parameters(names)
    # the code's defaults (nodes.common.declare keeps them), not the overrides it was built with
    defaults = getattr(node, 'declared_defaults', {})
    params = {n: _parameter(name, n, d, defaults.get(n, node._parameters[n].value))
              for n, d in zip(names, descriptors, strict=True) if n not in RCLPY_PARAMETERS}
    publishers = sorted({(p.topic_name, _type_name(p.msg_type), _qos(p.qos_profile))
                         for p in node.publishers if p.topic_name not in STANDARD_TOPICS})
    subscriptions = sorted({(s.topic_name, _type_name(s.msg_type), _qos(s.qos_profile))
                            for s in node.subscriptions
                            if s.topic_name not in STANDARD_TOPICS})
    services = sorted({(s.srv_name.replace('~', f'/{name}', 1), _type_name(s.srv_type))
                       for s in node.services if not s.srv_name.endswith(OWN_SERVICES)})
    return {'parameters': params,
            'publishes': [dict(zip(('topic', 'type', 'qos'), p, strict=True))
                          for p in publishers],
            'subscribes': [dict(zip(('topic', 'type', 'qos'), s, strict=True))
                           for s in subscriptions],
            'services': [dict(zip(('name', 'type'), s, strict=True)) for s in services]}


def collect() -> dict:
    """{node name: its interfaces} for every node, built one at a time."""
    import rclpy
    from rclpy.parameter import Parameter

    from ..nodes.common import declare_executor
    from ..nodes.compose import node_classes
    from ..nodes.intra import IntraProcess
    from ..nodes.loop_node import LoopNode
    out = {}
    rclpy.init(args=['--ros-args', '--log-level', 'fatal'])
    try:
        with tempfile.TemporaryDirectory(prefix='exo_interfaces_') as tmp:
            builders = {'rt_loop': lambda **kw: LoopNode(IntraProcess(), **kw)}
            builders.update(node_classes())
            for name, build in sorted(builders.items()):
                overrides = [Parameter(k, value=v)
                             for k, v in hardware_safe(name, Path(tmp)).items()]
                node = build(parameter_overrides=overrides)
                if name != 'rt_loop':  # run alone, run_node declares it too
                    declare_executor(node)
                try:
                    out[name] = describe_node(name, node)
                finally:
                    if hasattr(node, 'close'):
                        node.close()
                    node.destroy_node()
    finally:
        rclpy.shutdown()
    return out


def registry(spec: dict) -> str:
    """exo_teleop/interfaces.json: each node's parameters (type, default, range, read-only)."""
    slim = {node: {name: {k: v for k, v in p.items() if k != 'description'}
                   for name, p in d['parameters'].items()} for node, d in spec.items()}
    return json.dumps(slim, indent=1, sort_keys=True) + '\n'


def node_file(node: str, params: dict) -> str:
    """config/<node>.yaml: every parameter at its default, commented."""
    import yaml
    lines = [f'# {node}: {NODE_ROLES.get(node, "")}',
             '# Every parameter at its default, generated from the declarations (make '
             'interfaces);', f'# ros2 run exo_teleop {node} --ros-args --params-file '
             f'config/{node}.yaml', '/**:', '  ros__parameters:']
    for name, p in sorted(params.items()):
        unit = f' [{p["unit"]}]' if 'unit' in p else ''
        bounds = f', {_range(p)}' if _range(p) else ''
        text = UNIT.sub('', p['description']).strip()
        lines.append(f'    # {text}{unit}{bounds}; '
                     f'{"read at start" if p["read_only"] else "changeable while running"}')
        value = yaml.safe_dump({name: p['default']}, default_flow_style=True, width=1000)
        value = value.strip()[1:-1].strip()  # {name: value} -> name: value
        if (node, name) in DYNAMIC_DEFAULTS:
            lines.append(f'    # {name}: {p["default"]}')
        else:
            lines.append(f'    {value}')
    return '\n'.join(lines) + '\n'


def _value(value) -> str:
    text = json.dumps(value)
    return f'`{text}`' if len(text) < 60 else f'`{text[:56]}...`'


def _bound(value) -> str:
    return str(value) if isinstance(value, int) else f'{value:g}'


def _range(p: dict) -> str:
    if 'min' in p and 'max' in p:
        return f'{_bound(p["min"])} .. {_bound(p["max"])}'
    if 'min' in p:
        return f'>= {_bound(p["min"])}'
    if 'max' in p:
        return f'<= {_bound(p["max"])}'
    return ''


def session_values() -> dict:
    """{node: {parameter: value}} that config/bringup.yaml sets (the default session's)."""
    import yaml
    raw = yaml.safe_load((PACKAGE.parent / 'config' / 'bringup.yaml').read_text())
    out = {}
    for node, section in raw.items():
        flat, todo = {}, [('', section['ros__parameters'] or {})]
        while todo:
            prefix, params = todo.pop()
            for key, value in params.items():
                if isinstance(value, dict):
                    todo.append((f'{prefix}{key}.', value))
                else:
                    flat[f'{prefix}{key}'] = value
        out[node] = flat
    return out


def markdown(spec: dict) -> str:
    """docs/interfaces.md."""
    lines = ['# Interface reference', '',
             'Generated from the nodes\' own declarations by `make interfaces` '
             '(`python -m exo_teleop.tools.interfaces`); `test/tools/test_interfaces.py` fails '
             'when this page and the code disagree. Frames and signs: '
             '[model and conventions](model.md). Parameters marked *start* are read once; the '
             'others can be changed on a running node (`exo-teleop ctl param set NODE NAME '
             'VALUE`); limits can only be tightened while it runs. *bringup.yaml*: the value '
             'the default session (`exo-teleop bringup`, config/bringup.yaml) sets, where it '
             'sets one.', '']
    session = session_values()
    topics = {}
    for node, d in spec.items():
        for kind in ('publishes', 'subscribes'):
            for t in d[kind]:
                topics.setdefault(t['topic'], {'type': t['type'], 'publishes': set(),
                                               'subscribes': set()})[kind].add(node)
    lines += ['## Topics', '', '| topic | type | published by | subscribed by | frame | '
              'nominal rate | carries |', '|---|---|---|---|---|---|---|']
    for topic, t in sorted(topics.items()):
        frame, rate, carries = TOPICS.get(topic, ('', '', ''))
        lines.append(f'| `{topic}` | {t["type"]} | {", ".join(sorted(t["publishes"])) or "-"} '
                     f'| {", ".join(sorted(t["subscribes"])) or "-"} | {frame} | {rate} | '
                     f'{carries} |')
    lines += ['', 'Fields, per message type as these topics use them:', '']
    for type_name, text in sorted(FIELDS.items()):
        lines.append(f'- **{type_name}**: {text}')
    for node, d in sorted(spec.items()):
        lines += ['', f'## {node}', '', NODE_ROLES.get(node, ''), '']
        for kind, label in (('publishes', 'Publishes'), ('subscribes', 'Subscribes')):
            if d[kind]:
                lines.append(f'{label}: ' + '; '.join(f'`{t["topic"]}` ({t["qos"]})'
                                                      for t in d[kind]) + '.')
        if d['services']:
            lines.append('Services: ' + '; '.join(f'`{s["name"]}` ({s["type"]})'
                                                  for s in d['services']) + '.')
        lines += ['', '| parameter | type | default | bringup.yaml | unit | range | set | '
                  'description |', '|---|---|---|---|---|---|---|---|']
        for name, p in sorted(d['parameters'].items()):
            description = UNIT.sub('', p['description']).strip().replace('|', '\\|')
            in_session = session.get(node, {})
            override = _value(in_session[name]) if name in in_session else ''
            lines.append(f'| `{name}` | {p["type"]} | {_value(p["default"])} | {override} | '
                         f'{p.get("unit", "")} | {_range(p)} | '
                         f'{"start" if p["read_only"] else "running"} | {description} |')
    return '\n'.join(lines) + '\n'


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='interfaces', description=__doc__.split('\n\n')[0])
    parser.add_argument('--check', action='store_true',
                        help='exit 1 if docs/interfaces.md, exo_teleop/interfaces.json or a '
                             'config/<node>.yaml differs from the code')
    args = parser.parse_args(argv)
    spec = collect()
    wanted = {DOC: markdown(spec), REGISTRY: registry(spec)}
    wanted.update({PACKAGE.parent / 'config' / f'{node}.yaml': node_file(node, d['parameters'])
                   for node, d in spec.items()})
    stale = [path for path, text in wanted.items()
             if not path.exists() or path.read_text() != text]
    if args.check:
        for path in stale:
            print(f'interfaces: {path} differs from the code (make interfaces)',
                  file=sys.stderr)
        return 1 if stale else 0
    for path, text in wanted.items():
        path.write_text(text)
        print(f'interfaces: wrote {path}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
