"""The bringup's plan: the config file and --set overrides, which nodes run where, the DDS
scope and domains, the mock's ports, the teleoperation link's files, the parameter file the
children read. Nothing here starts a process."""

import os
from pathlib import Path

import yaml

from ..nodes.dds_scope import OPT_IN_VAR, apply_host_local, remote_env
from .interfaces import declared, unknown_name

REFERENCES = ('admittance', 'trajectory')
SEPARATE = ('recorder', 'mock_hardware', 'remote_sim')  # never composed on one executor
TOPOLOGIES = ('loop', 'separate')
LOCKSTEP_SETTLE_S = 0.5  # simulated time from start to enable


def load_config(path: str, nodes: dict | None = None) -> dict:
    """{node: {param: value}} of a ROS parameter file with per-node sections; a node or
    parameter that is not declared (in `nodes`, default every node's declarations) is refused
    (ValueError naming the closest name)."""
    try:
        with open(path, encoding='utf-8') as f:
            raw = yaml.safe_load(f) or {}
    except OSError as err:
        raise ValueError(f'--config {path}: {err.strerror}') from None
    except yaml.YAMLError as err:
        raise ValueError(f'--config {path}: not YAML ({err})') from None
    config = {}
    for node, section in raw.items():
        if not isinstance(section, dict) or 'ros__parameters' not in section:
            raise ValueError(f'--config {path}: section {node!r} needs ros__parameters')
        config[node] = flatten(section['ros__parameters'] or {})
    nodes = declared() if nodes is None else nodes
    for node, params in config.items():
        for param in params:
            if reason := unknown_name(node, param, nodes):
                raise ValueError(f'--config {path}: {reason}')
    return config


def flatten(params: dict, prefix: str = '') -> dict:
    """Nested parameter mappings as dotted names ({'hand': {'port': 1}} -> {'hand.port': 1})."""
    out = {}
    for key, value in params.items():
        if isinstance(value, dict):
            out.update(flatten(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def apply_overrides(config: dict, settings: list[str], nodes: dict | None = None) -> None:
    """--set NODE.PARAM=VALUE (VALUE parsed as YAML; PARAM may be dotted) into config; a node
    or parameter that is not declared (in `nodes`, default every node's declarations) is
    refused (ValueError naming the closest name)."""
    nodes = declared() if nodes is None else nodes
    for item in settings:
        key, sep, value = item.partition('=')
        node, dot, param = key.partition('.')
        if not sep or not dot or not param:
            raise ValueError(f'--set {item!r}: expected NODE.PARAM=VALUE')
        if reason := unknown_name(node, param, nodes):
            raise ValueError(f'--set {item!r}: {reason}')
        config.setdefault(node, {})[param] = yaml.safe_load(value)


def plan(args, config: dict) -> list[str]:
    """Node names to start, in order; adjusts config for the choices made."""
    driver = config.setdefault('motor_driver', {})
    mock = driver.get('can_interface', 'socketcan') != 'socketcan'
    if args.compose:  # one process on one executor: the separate topology, composed
        if args.lockstep:
            raise ValueError('--compose: not with --lockstep (lockstep is the loop)')
        args.topology = 'separate'
    if args.at and not args.lockstep:
        raise ValueError('--at: only with --lockstep (in real time, use the services)')
    if args.lockstep:
        if not mock:
            raise ValueError('--lockstep: needs mock hardware (motor_driver.can_interface '
                             'socketcan means the real motors)')
        if args.teleop:
            raise ValueError('--lockstep: --teleop is not supported yet (remote_sim runs on '
                             'timers, not in the loop)')
        args.topology = 'loop'
        config.setdefault('mock_hardware', {}).update(
            can_interface='virtual', lockstep=True, rdt_transport='inprocess')
        driver['can_interface'] = 'virtual'
        config.setdefault('ft_sensor', {})['transport'] = 'inprocess'
    if mock:  # the drivers talk to the mock's ports
        hw = config.setdefault('mock_hardware', {})
        if 'socketcand_port' in hw:
            driver['socketcand_port'] = hw['socketcand_port']
        for sensor in ('elbow', 'hand'):
            if f'{sensor}.port' in hw:
                config.setdefault('ft_sensor', {})[f'{sensor}.port'] = hw[f'{sensor}.port']
    if args.reference == 'admittance':
        # enabled once the motors are: integrated before, the reference would drift from
        # the arm while nothing holds it, and engaging would jerk the arm towards it
        config.setdefault('admittance', {})['enable_on_start'] = False
    if args.mode:
        config.setdefault('controller', {})['mode'] = args.mode
    if args.scenario:
        config.setdefault('mock_hardware', {})['scenario'] = args.scenario
    if args.record:
        config.setdefault('recorder', {})['output'] = str(Path(args.record).resolve())
    if args.topology == 'loop':
        # the loop runs at the driver's rate (one read and one write per cycle)
        config.setdefault('rt_loop', {})['rate_hz'] = float(driver.get('rate_hz', 1000.0))
        if args.recorder == 'dds':  # it records what the broadcaster publishes: all of it
            config['rt_loop'].setdefault('outside_rate_hz', 0.0)
    elif not args.compose and args.executor:
        for section in config.values():
            section['executor'] = args.executor
    names = ['mock_hardware'] if mock else []
    names += ['motor_driver', 'ft_sensor', 'momentum_observer', args.reference, 'controller']
    names += ['teleop_bridge'] if args.teleop else []
    names += ['remote_sim'] if args.teleop == 'sim' else []
    if args.record:
        recorder_first = args.topology == 'separate' or args.recorder == 'dds'
        names = ['recorder'] + names if recorder_first else names + ['recorder']
    return names


def loop_members(args, names: list[str]) -> list[str]:
    """The nodes the loop process composes (the rest are processes of their own)."""
    outside = {'remote_sim'} | (set() if args.lockstep else {'mock_hardware'})
    if args.recorder == 'dds' and not args.lockstep:
        outside.add('recorder')
    return [n for n in names if n not in outside]


def lockstep_schedule(args) -> list:
    """[[t_s, action], ...] of a lockstep session (simulated seconds from the start)."""
    t_enable = LOCKSTEP_SETTLE_S
    schedule = [[t_enable, 'enable']]
    if args.reference == 'trajectory':
        schedule.append([t_enable, 'trajectory_start'])
    else:
        schedule.append([t_enable, 'admittance_enable'])
    if args.switch_off is not None:
        if args.reference == 'admittance':
            schedule.append([t_enable + args.switch_off, 'admittance_disable'])
        schedule.append([t_enable + args.switch_off, 'mode=zero'])
    for item in args.at:
        when, sep, action = item.partition(':')
        try:
            schedule.append([t_enable + float(when), action])
        except ValueError:
            raise ValueError(f'--at {item!r}: expected S:ACTION') from None
        if not sep or not action:
            raise ValueError(f'--at {item!r}: expected S:ACTION')
    return sorted(schedule, key=lambda item: item[0])


PRIVATE_DOMAINS = (150, 230)  # chosen per bringup (env.sh uses 10-99)
REMOTE_SIM_DOMAIN_OFFSET = 1  # --teleop sim: the simulated follower's domain (local + 1)
# remote_sim stands for another host: SCHED_FIFO, below the loop, the emulated devices and
# the bridge's link (at normal scheduling the loaded host starved it into link losses)
REMOTE_SIM_PRIORITY = 25
# the router between them (one host: --teleop sim with remote zenoh) one above the follower:
# it only forwards, in short bursts, and at the follower's own priority each of its hops
# waited for the follower's cycle to block (FIFO does not share a core between equals);
# one above, a round trip through it took 4.06 / 9.63 ms p50 / p99 against 4.66 / 11.27
ROUTER_PRIORITY = REMOTE_SIM_PRIORITY + 1


def dds_scope(args, names: list[str]) -> str:
    """The graph is host-local (nodes/dds_scope.py) unless --graph-on-network; with mock
    hardware or lockstep it also gets a domain of its own when ROS_DOMAIN_ID is unset, so
    that two simulated sessions on one host stay apart. Returns what is used, to print."""
    if args.graph_on_network:
        os.environ[OPT_IN_VAR] = '1'
    else:
        os.environ.pop(OPT_IN_VAR, None)
    chosen = ''
    if 'mock_hardware' in names and 'ROS_DOMAIN_ID' not in os.environ:
        low, high = PRIVATE_DOMAINS
        os.environ['ROS_DOMAIN_ID'] = str(low + os.getpid() % (high - low))
        chosen = ' (chosen by the bringup: mock hardware)'
    return apply_host_local() + chosen


def mock_ports(args, config: dict, names: list[str]) -> list[tuple[str, int, str]]:
    """(proto, port, what) the mock will listen on in real time (lockstep uses none)."""
    if 'mock_hardware' not in names or args.lockstep:
        return []
    hw = config.get('mock_hardware', {})
    ports = []
    if hw.get('can_interface', 'socketcand') == 'socketcand':
        ports.append(('tcp', int(hw.get('socketcand_port', 29536)), 'mock socketcand server'))
    if hw.get('rdt_transport', 'udp') == 'udp':
        for i, sensor in enumerate(hw.get('sensors', ['elbow', 'hand'])):
            ports.append(('udp', int(hw.get(f'{sensor}.port', 49152 + i)),
                          f'mock F/T sensor {sensor}'))
    return ports


def configure_teleop(args, config: dict) -> None:
    """--teleop sim: the bridge's link talks to remote_sim on this host, on the next domain,
    exactly as it would to a remote robot; --teleop bridge: its teleop_bridge.remote_*
    parameters say where the robot is."""
    if args.teleop != 'sim' or config.get('teleop_bridge', {}).get('remote') == 'zenoh':
        return  # zenoh: link/deploy.local_sim_link, once the log directory is known
    domain = (int(os.environ.get('ROS_DOMAIN_ID', '0')) + REMOTE_SIM_DOMAIN_OFFSET) % 233
    config.setdefault('teleop_bridge', {}).update(
        remote='link', remote_domain_id=domain, remote_discovery_range='LOCALHOST',
        remote_static_peers='', remote_interface='')


def remote_sim_env() -> dict:
    """remote_sim stands for the remote robot: its own host-local domain (see above)."""
    domain = (int(os.environ.get('ROS_DOMAIN_ID', '0')) + REMOTE_SIM_DOMAIN_OFFSET) % 233
    return remote_env(os.environ, domain, 'LOCALHOST', '', '')


def write_params(config: dict, path: Path) -> None:
    """The config back as a ROS parameter file."""
    path.write_text(yaml.safe_dump({node: {'ros__parameters': params}
                                    for node, params in config.items()}, sort_keys=False))
