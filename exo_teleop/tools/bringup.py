"""`exo-teleop bringup`: start the node graph, enable the motors, stop it safely.

Nodes: mock_hardware (unless motor_driver talks to real SocketCAN), motor_driver, ft_sensor,
momentum_observer, the reference node (admittance or trajectory), controller, with --teleop
teleop_bridge (+ remote_sim unless `--teleop bridge`: the follower runs elsewhere), and the
recorder with --record. Topologies:
- `loop` (default; docs/node-graph.md): the device and control nodes in one process, one
  real-time thread running read -> chain -> write at motor_driver.rate_hz with in-process
  delivery; mock_hardware and remote_sim are processes of their own; the recorder is
  composed in the loop process (`--recorder inprocess`, every message of the loop's topics
  serialized once) or its own DDS process (`--recorder dds`).
- `separate`: one process per node (or with --compose, one process on one executor).
- `--lockstep [--rate R]`: the loop with the mock's plant stepped in it, one process in
  simulated time (/clock, use_sim_time); R simulated seconds per wall second (0 = as fast as
  it goes); --duration and --switch-off count simulated seconds; same seed, same bag.
Every child gets its own session, so a Ctrl-C in the terminal reaches only the bringup,
which then:
1. calls /motor_driver/disable (zero torque, motors out of motor mode), then
2. stops every process it started (SIGINT, SIGKILL after a grace time), recorder last.
A child that dies on its own is a fault: the same shutdown, exit code 1.
Motors are enabled only once /exo/joint_states arrives. Logs: one file per child in --log-dir.
"""

import argparse
import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

from ..link.deploy import local_sim_link
from ..paths import config_path
from .bringup_plan import (  # noqa: F401 - the planning names benches and tests use from here
    LOCKSTEP_SETTLE_S,
    PRIVATE_DOMAINS,
    REFERENCES,
    REMOTE_SIM_DOMAIN_OFFSET,
    REMOTE_SIM_PRIORITY,
    ROUTER_PRIORITY,
    TOPOLOGIES,
    apply_overrides,
    configure_teleop,
    dds_scope,
    flatten,
    load_config,
    lockstep_schedule,
    loop_members,
    mock_ports,
    plan,
    remote_sim_env,
    write_params,
)
from .children import LOOP_EXECUTOR, Child, say, start_children, view_ports  # noqa: F401
from .ports import check_free
from .supervisor import Supervisor

JOINT_STATE_TIMEOUT_S = 30.0
SETTLE_S = 1.0  # after the first command, before enabling
ENABLE_ATTEMPTS = 5


def add_parser(sub, name: str) -> None:
    """Register the subcommand."""
    p = sub.add_parser(name, help='start the node graph (mock hardware by default)',
                       description=__doc__.split('\n\n', 1)[1],
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--config', default=str(config_path('bringup.yaml')),
                   help='ROS parameter file with one section per node')
    p.add_argument('--topology', choices=TOPOLOGIES, default='loop',
                   help='loop: the real-time loop (default); separate: one process per node')
    p.add_argument('--lockstep', action='store_true',
                   help='simulated time: the mock stepped inside the loop (deterministic)')
    p.add_argument('--rate', type=float, default=1.0,
                   help='lockstep pacing: simulated s per wall s (0 = as fast as it goes)')
    p.add_argument('--at', action='append', default=[], metavar='S:ACTION',
                   help='lockstep: run ACTION S simulated seconds after enabling (repeatable; '
                        'enable, disable, trajectory_start, admittance_enable, '
                        'admittance_disable, mode=MODE)')
    p.add_argument('--recorder', choices=('inprocess', 'dds'), default='inprocess',
                   help='loop topology: record in the loop process (default) or over DDS')
    p.add_argument('--compose', action='store_true',
                   help='all nodes in one process on one executor, each device node with its '
                        'own thread (no loop; implies --topology separate)')
    p.add_argument('--executor', choices=('events', 'single'),
                   help='rclpy executor (loop topology: of the loop process, default events, '
                        'the one with the smaller worst loop gap in bench/bench_loop.py; '
                        'separate: of every node, default each node\'s own; composed: single)')
    p.add_argument('--duration', type=float, default=0.0,
                   help='stop after this many seconds from enabling (0 = until Ctrl-C)')
    p.add_argument('--record', metavar='BAG', help='record every topic to this bag directory')
    p.add_argument('--reference', choices=REFERENCES, default='admittance',
                   help='reference source for the controller (default admittance)')
    p.add_argument('--mode', help="controller mode (overrides the config's)")
    p.add_argument('--scenario', help="mock_hardware arm scenario (overrides the config's)")
    p.add_argument('--switch-off', type=float, metavar='S',
                   help='S seconds after enabling: admittance off and controller to zero '
                        'torque (the paper\'s transparency experiment)')
    p.add_argument('--report', metavar='DIR',
                   help='after the run, write the session report of --record to DIR')
    p.add_argument('--teleop', nargs='?', const='sim', choices=('sim', 'bridge'),
                   help='also teleop_bridge, and with "sim" (the default) remote_sim, the '
                        'simulated follower; "bridge" for a follower running elsewhere')
    p.add_argument('--graph-on-network', action='store_true',
                   help='put every node of the exoskeleton on the network that the ROS '
                        'variables describe (default: host-local; only the teleop link is '
                        'on the network). Any host there can then command the motors.')
    p.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                   help='override one parameter (YAML value), repeatable')
    p.add_argument('--log-dir', help='child logs (default: a new temporary directory)')
    p.add_argument('--view', action='store_true',
                   help='open the live view with the session (exo-teleop view; the URL is '
                        'printed)')
    p.add_argument('--view-ports', default='9876,9090', metavar='GRPC,WEB',
                   help="the view's two ports on 127.0.0.1 (default 9876,9090)")
    p.set_defaults(run=run)


# -- configuration ------------------------------------------------------------------------
class StopRequest:
    """Set by SIGINT / SIGTERM."""

    def __init__(self):
        self.signal = None
        signal.signal(signal.SIGINT, self._handler)
        signal.signal(signal.SIGTERM, self._handler)

    def _handler(self, signum, frame) -> None:
        self.signal = signum

    def __bool__(self) -> bool:
        return self.signal is not None


def session_config(path: str) -> dict:
    """The nodes' sections of a config file; a rig's file (config/rig.yaml) also holds the
    rig check's section, which the session does not use (its names are checked all the
    same)."""
    from .rig_cmd import sections
    config = load_config(path, sections())
    config.pop('rig_check', None)
    return config


def run(args) -> int:
    """Start, enable, supervise, stop (see the module docstring)."""
    if args.report and not args.record:
        raise ValueError('--report needs --record BAG')
    if args.duration < 0 or (args.switch_off is not None and args.switch_off < 0):
        raise ValueError('--duration and --switch-off must be >= 0')
    record = Path(args.record) if args.record else None
    if record and record.exists() and (not record.is_dir() or any(record.iterdir())):
        raise ValueError(f'--record {args.record}: exists and is not empty (a bag is never '
                         'overwritten)')
    config = session_config(args.config)
    apply_overrides(config, args.set)
    names = plan(args, config)
    check_free(mock_ports(args, config, names))  # names whoever holds them
    if args.view:
        view_ports(args)  # refused before anything starts
    scope = dds_scope(args, names)  # before anything reads ROS_DOMAIN_ID
    configure_teleop(args, config)
    log_dir = Path(args.log_dir or tempfile.mkdtemp(prefix='exo_bringup_'))
    log_dir.mkdir(parents=True, exist_ok=True)
    router = local_sim_link(config, log_dir / 'zenoh') if args.teleop == 'sim' else None
    params = log_dir / 'params.yaml'
    write_params(config, params)
    stop = StopRequest()
    say(scope)
    if args.graph_on_network:
        say('WARNING: --graph-on-network: every node of the exoskeleton is on the network '
            'of the ROS variables; any host there can publish /exo/command and call the '
            "driver's services")
    executor = args.executor or ('single' if args.compose else 'per node')
    if args.lockstep:
        return run_lockstep(args, names, params, log_dir, stop)
    supervisor = Supervisor()
    from .operator import socket_path
    if not supervisor.serve(socket_path()):  # `exo-teleop ctl` through this process
        say(f'another bringup answers ctl on ROS_DOMAIN_ID {os.environ.get("ROS_DOMAIN_ID")}: '
            'ctl reaches this session through DDS')
    # the router stands for the network between the sites: real-time, above the follower
    children = [Child('router', [sys.executable, '-m', *router], log_dir / 'router.log',
                      priority=ROUTER_PRIORITY)] \
        if router else []
    children += start_children(args, names, params, executor, log_dir)
    topology = 'loop' if args.topology == 'loop' else \
        ('composed, ' if args.compose else '') + f'{executor} executor'
    say(f'started {", ".join(c.label for c in children)} ({topology}); logs in {log_dir}')
    code, timeline = 0, {}
    try:
        code = supervise(args, supervisor, children, stop, timeline)
    finally:
        shutdown(supervisor, children)
        supervisor.close()
    if code == 0 and args.report:
        code = write_report(args, timeline)
    return code


def run_lockstep(args, names: list[str], params: Path, log_dir: Path, stop) -> int:
    """One process in simulated time; the schedule runs inside it (exact cycles)."""
    children = start_children(args, names, params, 'single', log_dir)
    child = children[0]
    say(f'lockstep: {",".join(names)} in one process at {args.rate:g}x '
        f'(0 = as fast as it goes); logs in {log_dir}')
    while child.alive() and not stop:
        time.sleep(0.05)
    if stop:
        say(f'{signal.Signals(stop.signal).name}: stopping')
    code = child.stop(grace_s=30.0)
    for other in children[1:]:  # the view
        other.stop()
    if code not in (0, -signal.SIGINT):
        say(f'lockstep process exited with code {code}; last lines:\n{child.tail()}')
        return 1
    timeline_path = log_dir / 'timeline.json'
    if not timeline_path.exists():
        return 0 if stop else 1
    lockstep = json.loads(timeline_path.read_text())
    actions = lockstep['actions_s']
    say(f'lockstep done: {lockstep["end_s"] - 1.0:.3f} simulated s in '
        f'{lockstep["wall_s"]:.2f} wall s ({lockstep["cycles"]} cycles)')
    if 'enable' not in actions:
        say('motors were never enabled')
        return 1
    timeline = {'enabled_unix_s': actions['enable'], 'end_unix_s': lockstep['end_s']}
    if 'mode=zero' in actions:
        timeline['switch_off_unix_s'] = actions['mode=zero']
    return write_report(args, timeline) if args.report else 0


def dead_child(children: list[Child]) -> Child | None:
    return next((c for c in children if not c.alive()), None)


def supervise(args, supervisor: Supervisor, children: list[Child], stop: StopRequest,
              timeline: dict) -> int:
    """Wait for joint states, enable, run the schedule; returns the exit code."""
    deadline = time.monotonic() + JOINT_STATE_TIMEOUT_S
    for topic in ('/exo/joint_states', '/exo/command'):
        while supervisor.counts[topic] == 0:
            if stop:
                return 0
            if (dead := dead_child(children)) or time.monotonic() > deadline:
                return fail(dead, f'no {topic}' if dead is None else '')
            time.sleep(0.05)
    time.sleep(SETTLE_S)  # let every node finish starting before torque flows
    supervisor.forget_errors()  # those of the start-up (no F/T data yet, ...)
    for _ in range(ENABLE_ATTEMPTS):  # a motor reply late by a host stall refuses enable
        ok, message = supervisor.trigger('/motor_driver/enable')
        if ok or stop:
            break
        say(f'enable refused ({message}); retrying')
        time.sleep(0.5)
    if not ok:
        say(f'enable failed: {message}')
        return 1
    # the trajectory, or the admittance model at rest at this posture (no reference drifted
    # meanwhile); without it every controller but zero gives zero torque: not the session asked
    service = '/trajectory/start' if args.reference == 'trajectory' else '/admittance/enable'
    for _ in range(ENABLE_ATTEMPTS):
        started, reason = supervisor.trigger(service)
        if started or stop:
            break
        say(f'{service} refused ({reason}); retrying')
        time.sleep(0.5)
    say(f'{service}: {reason}')
    if not started and not stop:
        say(f'{service} failed: stopping (the motors are disabled on the way out)')
        return 1
    timeline['enabled_unix_s'] = time.time()
    say(f'motors enabled ({message}); {"Ctrl-C to stop" if not args.duration else ""}'
        f'{f"running {args.duration:g} s" if args.duration else ""}')
    t_enable = time.monotonic()
    switched = args.switch_off is None
    reported = 0
    while not stop:
        elapsed = time.monotonic() - t_enable
        if args.duration and elapsed >= args.duration:
            break
        if not switched and elapsed >= args.switch_off:
            switched = True
            timeline['switch_off_unix_s'] = time.time()
            switch_off(supervisor, args.reference)
        if dead := dead_child(children):
            return fail(dead, '')
        while reported < len(supervisor.errors):
            say(f'ERROR {supervisor.errors[reported]}')
            reported += 1
        time.sleep(0.02)
    timeline['end_unix_s'] = time.time()
    if stop:
        say(f'{signal.Signals(stop.signal).name}: stopping')
    return 0


def switch_off(supervisor: Supervisor, reference: str) -> None:
    """The transparency experiment's switch: admittance off, controller to zero torque."""
    if reference == 'admittance':
        ok, message = supervisor.trigger('/admittance/disable')
        say(f'admittance disable: {message}')
    reason = supervisor.set_parameter('controller', 'mode', 'zero')
    say('controller mode -> zero' + (f' failed: {reason}' if reason else ''))


def fail(child: Child | None, reason: str) -> int:
    if child is not None:
        say(f'{child.label} exited with code {child.proc.returncode}; last lines:\n'
            f'{child.tail()}')
    else:
        say(f'{reason} within {JOINT_STATE_TIMEOUT_S:g} s')
    return 1


def shutdown(supervisor: Supervisor, children: list[Child]) -> None:
    """Motors first, then every child (recorder last)."""
    if any(c.alive() and c.label in ('motor_driver', 'compose') for c in children):
        ok, message = supervisor.trigger('/motor_driver/disable', timeout_s=2.0)
        say(f'motors disabled ({message})' if ok else f'disable: {message}')
    for child in sorted(reversed(children), key=lambda c: c.label == 'recorder'):
        code = child.stop()
        if code not in (0, -signal.SIGINT):
            say(f'{child.label} exited with code {code} (log {child.log_path})')
    say('all processes stopped')


def write_report(args, timeline: dict) -> int:
    """The session report, with admittance-on / -off windows when --switch-off was used."""
    from .report_cmd import summary_table, write
    windows = None
    if 'switch_off_unix_s' in timeline:
        windows = {'on': (timeline['enabled_unix_s'], timeline['switch_off_unix_s']),
                   'off': (timeline['switch_off_unix_s'], timeline['end_unix_s'])}
    elif 'enabled_unix_s' in timeline:
        windows = {'run': (timeline['enabled_unix_s'], timeline['end_unix_s'])}
    result = write(args.record, args.report, windows)
    print(summary_table(result))
    return 0

