"""`exo-teleop bringup`: start the node graph, enable the motors, stop it safely.

Nodes: mock_hardware (unless motor_driver talks to real SocketCAN), motor_driver, ft_sensor,
momentum_observer, the reference node (admittance or trajectory), controller, with --teleop
teleop_bridge (+ remote_sim unless `--teleop bridge`: the follower runs elsewhere), and the
recorder with --record. Topologies:
- `loop` (default; DESIGN section 10): the device and control nodes in one process, one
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
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

from ..link.deploy import local_sim_link
from ..nodes.common import die_with_parent
from ..nodes.dds_scope import OPT_IN_VAR, apply_host_local, remote_env
from ..paths import config_path
from ..realtime import fifo_preexec
from . import view_cmd
from .ports import check_free, taken

STOP_GRACE_S = 5.0
JOINT_STATE_TIMEOUT_S = 30.0
REFERENCES = ('admittance', 'trajectory')
SEPARATE = ('recorder', 'mock_hardware', 'remote_sim')  # never composed on one executor
TOPOLOGIES = ('loop', 'separate')
LOOP_EXECUTOR = 'events'  # bench_loop: smaller worst gap and more cycles on time than single
LOCKSTEP_SETTLE_S = 0.5  # simulated time from start to enable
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
def load_config(path: str) -> dict:
    """{node: {param: value}} of a ROS parameter file with per-node sections."""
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


def apply_overrides(config: dict, settings: list[str]) -> None:
    """--set NODE.PARAM=VALUE (VALUE parsed as YAML; PARAM may be dotted) into config."""
    for item in settings:
        key, sep, value = item.partition('=')
        node, dot, param = key.partition('.')
        if not sep or not dot or not param:
            raise ValueError(f'--set {item!r}: expected NODE.PARAM=VALUE')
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


# -- processes ----------------------------------------------------------------------------
class Child:
    """One started process and its log file; it dies with the bringup."""

    def __init__(self, label: str, argv: list[str], log_path: Path, env: dict | None = None,
                 priority: int = 0):
        self.label = label
        self.log_path = log_path
        self._log = open(log_path, 'w', encoding='utf-8')  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(  # noqa: PLW1509 - prctl and sched_setscheduler only
            argv, stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True, env=env,
            preexec_fn=fifo_preexec(priority, die_with_parent(os.getpid())))

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, grace_s: float = STOP_GRACE_S) -> int:
        """SIGINT, then SIGKILL after grace_s; returns the exit code."""
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode

    def tail(self, lines: int = 15) -> str:
        if not self._log.closed:
            self._log.flush()
        text = self.log_path.read_text(encoding='utf-8', errors='replace').splitlines()
        return '\n'.join(text[-lines:])


def start_children(args, names: list[str], params: Path, executor: str,
                   log_dir: Path) -> list[Child]:
    """The processes for `names` in the chosen topology (the view, with --view, last in the
    list but started first: the session starts once it subscribes, so that it shows all of
    it; a 2 s lockstep session was over before a view started beside it had seen a message)."""
    ros_args = ['--ros-args', '--params-file', str(params)]
    py = [sys.executable, '-m']
    view = start_view(args, py, log_dir) if getattr(args, 'view', False) else None
    if args.topology == 'loop':
        members = loop_members(args, names)
        own = [n for n in names if n not in members]
        compose = ['--topology', 'loop', '--executor', args.executor or LOOP_EXECUTOR]
        if args.lockstep:
            duration = LOCKSTEP_SETTLE_S + args.duration if args.duration else 0.0
            compose += ['--lockstep', '--speed', str(args.rate), '--duration', str(duration),
                        '--schedule', json.dumps(lockstep_schedule(args)),
                        '--timeline', str(log_dir / 'timeline.json')]
    elif args.compose:
        members = [n for n in names if n not in SEPARATE]
        own = [n for n in names if n in SEPARATE]
        compose = ['--executor', executor]
    else:
        members, own = [], names
    children = [Child(name, py + [f'exo_teleop.nodes.{name}'] + ros_args,
                      log_dir / f'{name}.log',
                      env=remote_sim_env() if name == 'remote_sim' else None,
                      priority=REMOTE_SIM_PRIORITY if name == 'remote_sim' else 0)
                for name in own]
    if members:
        children.append(Child('compose', py + ['exo_teleop.nodes.compose', '--nodes',
                                               ','.join(members), *compose] + ros_args,
                              log_dir / 'compose.log'))
    return children + ([view] if view is not None else [])


VIEW_START_TIMEOUT_S = 60.0  # the view's imports and its viewer server, on a loaded host


def start_view(args, py: list[str], log_dir: Path) -> Child:
    """The view child, started and waited for until it says it subscribes ('view: live'),
    at most VIEW_START_TIMEOUT_S; the session starts after it either way."""
    grpc, web = view_ports(args)
    view = Child('view', py + ['exo_teleop.tools.cli', 'view', '--port', str(grpc),
                               '--web-port', str(web)], log_dir / 'view.log')
    say(f'view: open {view_cmd.viewer_url(grpc, web)[1]}')
    end = time.monotonic() + VIEW_START_TIMEOUT_S
    while view.alive() and time.monotonic() < end:
        if 'view: live' in view.log_path.read_text(encoding='utf-8', errors='replace'):
            say('view: live; starting the session')
            return view
        time.sleep(0.05)
    say(f'view: not live after {VIEW_START_TIMEOUT_S:.0f} s (exit code '
        f'{view.proc.poll()}); starting the session without waiting. Its last lines:\n'
        f'{view.tail()}')
    return view


def view_ports(args) -> tuple[int, int]:
    """--view-ports as (gRPC, web), checked free on 127.0.0.1."""
    try:
        grpc, web = (int(p) for p in args.view_ports.split(','))
    except ValueError:
        raise ValueError(f'--view-ports: two ports GRPC,WEB, got {args.view_ports!r}') from None
    for port in (grpc, web):
        if not 1 <= port <= 65535 or grpc == web:
            raise ValueError(f'--view-ports: two different ports 1..65535, got {args.view_ports}')
        if taken('tcp', port):
            raise ValueError(f'--view-ports: 127.0.0.1:{port} is taken')
    return grpc, web


# -- the supervising node ---------------------------------------------------------------------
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
        self.node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


# -- run ------------------------------------------------------------------------------------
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


def say(text: str) -> None:
    print(f'bringup: {text}', flush=True)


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
    config = load_config(args.config)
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
    # the router stands for the network between the sites: real-time like the follower
    children = [Child('router', [sys.executable, '-m', *router], log_dir / 'router.log',
                      priority=REMOTE_SIM_PRIORITY)] \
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

