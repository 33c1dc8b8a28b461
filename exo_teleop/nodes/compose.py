"""Several nodes in one process: on one executor, or as the real-time loop.

    python -m exo_teleop.nodes.compose --nodes motor_driver,ft_sensor,... \
        [--topology executor|loop] [--executor single|events] \
        [--lockstep [--speed R] [--duration S] [--schedule JSON] [--timeline FILE]] \
        --ros-args --params-file bringup.yaml

Each node takes its parameters from its own section of the file, as with one process each.

- `executor`: the nodes spin on one executor (each device node keeps its own thread).
- `loop`: an in-process hub hands every message a composed node publishes to the composed
  subscribers directly (nodes/intra.py), and one loop thread (node `rt_loop`, built first)
  runs read -> chain -> write at rate_hz; the executor in the main thread serves services,
  parameters and outside topics. The nodes are built in `rt_loop.chain`'s order, whatever
  the order of `--nodes`, and the chain is checked against their topics (nodes/chain.py).
- `--lockstep` (implies loop): the mock's plant is stepped in the loop, the loop publishes
  /clock and every node runs with use_sim_time. `--schedule` runs actions at exact simulated
  times after the start ([[t_s, action], ...]; actions: enable, disable, trajectory_start,
  admittance_enable, admittance_disable, mode=MODE); the process exits after `--duration`
  simulated seconds and writes the simulated time of each action to `--timeline`.
- `--wait-subscriber TOPIC` (the loop publishing to DDS itself, as in lockstep): the first
  cycle waits, at most WAIT_SUBSCRIBER_S, until a subscriber outside the process is matched
  on TOPIC. `bringup --view` passes it, so that its view, started first, is matched before
  the session begins and shows all of it (DDS discovery took over a 2 s session's length
  on a loaded host). With the broadcaster, the broadcaster serves outside subscribers and
  the loop does not wait.
"""

import argparse
import json
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException

from ..realtime import promote_process
from . import chain
from .common import (
    EXECUTORS,
    GIL_SWITCH_INTERVAL_S,
    ParameterError,
    make_executor,
    spin_once,
    start_host_local,
)

TOPOLOGIES = ('executor', 'loop')
WAIT_SUBSCRIBER_S = 10.0


def node_classes() -> dict:
    """Executable name -> node class, for every node that can be composed."""
    from .admittance import AdmittanceNode
    from .controller import ControllerNode
    from .ft_sensor import FtSensor
    from .mock_hardware import MockHardware
    from .momentum_observer import MomentumObserverNode
    from .motor_driver import MotorDriver
    from .recorder import Recorder
    from .trajectory import TrajectoryNode
    classes = [MockHardware, MotorDriver, FtSensor, MomentumObserverNode, ControllerNode,
               AdmittanceNode, TrajectoryNode, Recorder]
    try:
        from .remote_sim import RemoteSim
        from .teleop_bridge import TeleopBridge
        classes += [TeleopBridge, RemoteSim]
    except ImportError:
        pass
    return {cls.NAME: cls for cls in classes}


def parse_args(argv: list[str]):
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    own = argv[:len(argv) - len(ros_args)]
    parser = argparse.ArgumentParser(prog='compose', description=__doc__.split('\n')[0])
    parser.add_argument('--nodes', required=True, help='comma-separated executable names')
    parser.add_argument('--executor', choices=EXECUTORS, default='single')
    parser.add_argument('--topology', choices=TOPOLOGIES, default='executor')
    parser.add_argument('--lockstep', action='store_true')
    parser.add_argument('--speed', type=float, default=0.0,
                        help='lockstep: simulated seconds per wall second (0 = flat out)')
    parser.add_argument('--duration', type=float, default=0.0,
                        help='lockstep: simulated seconds, then exit (0 = until Ctrl-C)')
    parser.add_argument('--schedule', default='[]', help='lockstep: JSON [[t_s, action], ...]')
    parser.add_argument('--timeline', help='lockstep: write the actions\' times (JSON) here')
    parser.add_argument('--wait-subscriber', metavar='TOPIC',
                        help='loop: start once a DDS subscriber of TOPIC is matched '
                             f'(at most {WAIT_SUBSCRIBER_S:g} s)')
    args = parser.parse_args(own)
    if args.lockstep:
        args.topology = 'loop'
        ros_args = ros_args or ['--ros-args']
        ros_args = ros_args + ['-p', 'use_sim_time:=true']
    return args, ros_args


def _admittance_enable(node) -> tuple[bool, str]:
    try:
        return True, node.enable()
    except RuntimeError as err:
        return False, str(err)


class Schedule:
    """Lockstep actions by name, run in the loop thread at their simulated time."""

    def __init__(self, nodes: dict, loop, timeline: dict):
        self.nodes, self.loop, self.timeline = nodes, loop, timeline

    def add(self, t_rel_s: float, action: str) -> None:
        from .rt_loop import LOCKSTEP_START_S
        self.loop.at(LOCKSTEP_START_S + t_rel_s, action, lambda: self.run(action))

    def run(self, action: str) -> None:
        from rclpy.parameter import Parameter
        actions = {'enable': ('motor_driver', lambda n: n.enable()),
                   'disable': ('motor_driver', lambda n: n.disable()),
                   'trajectory_start': ('trajectory', lambda n: (True, n.start())),
                   'admittance_enable': ('admittance', _admittance_enable),
                   'admittance_disable': ('admittance', lambda n: (True, n.disable()))}
        if action.startswith('mode='):
            result = self.nodes['controller'].set_parameters(
                [Parameter('mode', value=action.split('=', 1)[1])])[0]
            ok, message = result.successful, result.reason
        elif action in actions and actions[action][0] in self.nodes:
            name, call = actions[action]
            ok, message = call(self.nodes[name])
        else:
            ok, message = False, f'unknown action or node not composed: {action}'
        self.timeline[action] = self.loop.t_s
        sys.stdout.write(f'compose: t={self.loop.t_s:.3f} s {action}: '
                         f'{"ok" if ok else "FAILED"} {message}\n')
        sys.stdout.flush()


def build(names: list[str], classes: dict, args, hub, nodes: dict, executor):
    """Construct rt_loop (loop topology) and the named nodes in order onto `executor`."""
    loop_node = None
    if hub is not None:
        from .loop_node import LoopNode
        loop_node = LoopNode(hub, lockstep=args.lockstep, speed=args.speed,
                             duration_s=args.duration)
        nodes['rt_loop'] = loop_node
        executor.add_node(loop_node)
    if loop_node is not None:  # in the chain's order: the cycle's (nodes/chain.py)
        names = chain.ordered(names, loop_node.chain)
    for name in names:
        nodes[name] = classes[name]()
        executor.add_node(nodes[name])
    if hub is not None:
        hub.finalize()
    if loop_node is not None:
        chain.check(hub.edges(), loop_node.chain, loop_node.previous_cycle, loop_node.at_write)
    return loop_node


def wait_subscriber(hub, topic: str, timeout_s: float) -> None:
    """Until a DDS subscription outside this process is matched on `topic` (the loop's own
    publisher of it), at most timeout_s; says which. Nothing to wait for with a broadcaster
    (it matches outside subscribers itself) or when nothing composed publishes `topic`."""
    publishers = hub.publishers_of(topic)
    if hub.broadcaster is not None or not publishers:
        return
    start = time.monotonic()
    while time.monotonic() - start < timeout_s:
        if any(p.dds_subscription_count() > 0 for p in publishers):
            sys.stdout.write(f'compose: {topic} matched outside after '
                             f'{time.monotonic() - start:.2f} s; starting\n')
            return
        time.sleep(0.01)
    sys.stdout.write(f'compose: no subscriber of {topic} after {timeout_s:g} s; starting\n')


def main(argv=None) -> int:
    """Construct the named nodes in order, spin them, close them in reverse."""
    args, ros_args = parse_args(sys.argv[1:] if argv is None else argv)
    classes = node_classes()
    names = [n for n in args.nodes.split(',') if n]
    unknown = [n for n in names if n not in classes]
    if unknown:
        sys.stderr.write(f'compose: error: --nodes: unknown {unknown}; known {sorted(classes)}\n')
        return 2
    try:
        schedule = [(float(t), str(a)) for t, a in json.loads(args.schedule)]
    except (ValueError, TypeError) as err:
        sys.stderr.write(f'compose: error: --schedule: {err}\n')
        return 2
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    if start_host_local('compose') is None:
        return 2
    rclpy.init(args=['compose', *ros_args])
    nodes, timeline = {}, {}
    hub = None
    if args.topology == 'loop':
        from .intra import IntraProcess
        hub = IntraProcess().__enter__()
    code = 0
    try:
        executor = make_executor(args.executor)
        loop_node = build(names, classes, args, hub, nodes, executor)
        if loop_node is not None:
            plan = Schedule(nodes, loop_node.loop, timeline)
            for t_rel, action in schedule:
                plan.add(t_rel, action)
            if args.wait_subscriber:
                wait_subscriber(hub, args.wait_subscriber, WAIT_SUBSCRIBER_S)
            loop_node.loop.start()
            priority = loop_node.loop.p.thread_priority
            if priority > 1 and not loop_node.loop.p.lockstep:
                # the executor thread and every other Python thread (the recorder's writer)
                # share the loop's GIL: real-time too, one below it, or a CPU hog that
                # preempts one while it holds the GIL stalls the loop (inversion)
                promote_process(priority - 1, loop_node.loop.errors)
        wall0 = time.perf_counter()
        # every spin_once rebuilds the wait set in Python (ms with this many entities): wake
        # only for work, and for the loop's end through a guard condition
        timeout_s = 0.1  # the EventsExecutor has no guard conditions: it polls for the end
        if args.executor == 'single':
            wake = nodes[names[0]].create_guard_condition(lambda: None)
            if loop_node is not None:
                loop_node.loop.on_done = wake.trigger
            timeout_s = 1.0
        while rclpy.ok() and not (loop_node is not None and loop_node.loop.done()):
            spin_once(executor, timeout_s)
        if loop_node is not None and args.timeline:
            write_timeline(args.timeline, timeline, loop_node, time.perf_counter() - wall0)
    except chain.ChainError as err:
        sys.stderr.write(f'rt_loop: error: {err}\n')
        code = 2
    except ParameterError as err:
        failed = next((n for n in ['rt_loop', *names] if n not in nodes), '?')
        sys.stderr.write(f'{failed}: error: {err}\n')
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        close_all(nodes)
        if hub is not None and hub.broadcaster is not None:
            hub.broadcaster.close()  # after the nodes: what they publish closing goes out
            sys.stdout.write(f'compose: outside {json.dumps(hub.broadcaster.counts)}\n')
        if hub is not None:
            counts = {topic: published for topic, (published, _) in hub.counts().items()}
            sys.stdout.write(f'compose: published {json.dumps(counts)}\n')
            hub.__exit__(None, None, None)
        if rclpy.ok():
            rclpy.shutdown()
    return code


def write_timeline(path: str, timeline: dict, loop_node, wall_s: float) -> None:
    loop = loop_node.loop
    out = {'actions_s': timeline, 'end_s': loop.t_s, 'cycles': loop.cycles, 'wall_s': wall_s,
           'loop_cpu_s': loop.cpu_s, 'overruns': loop.overruns, 'stats': loop_node.last_stats}
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(out, f, indent=1)


def close_all(nodes: dict) -> None:
    """The loop first (no stage may run on a closed bus), then every node in reverse."""
    if 'rt_loop' in nodes:
        nodes['rt_loop'].close()
    for node in reversed(list(nodes.values())):
        try:
            node.close()
        finally:
            node.destroy_node()


if __name__ == '__main__':
    raise SystemExit(main())
