"""Fault campaign: every fault the mock and the graph can produce, injected at random times
into one long recorded session, with the time to zero torque taken from the mock's truth.

The session is the default one (config/bringup.yaml: mock hardware, 1 kHz, the real-time
loop with motor_driver, ft_sensor, admittance, teleop_bridge and the recorder in it), with the
controller and the momentum observer as processes of their own so that they can be killed,
and remote_sim behind the bridge's teleop link. The bench is the outside world: it injects,
watches /diagnostics, the mock's truth (/mock/truth/joint_states at 250 Hz) and the feedback
torque, then clears the fault, restarts what it killed, re-enables the motors and checks that
torque flows again.

Per fault: injected, detected (the reaction the README documents), time to zero torque
(p50 / max, the truth's first sample with every |tau| < 0.02 N m after the injection) against
its documented bound, recovered. Also: crashes (a child that died unasked, a traceback in a
log), joint states missing from the bag (the driver's own count against the bag's), false
faults (a driver fault outside every injected motor fault). Asserts nothing.

Run: `python bench/bench_faults.py [--duration 600] [--seed 0]` with env.sh sourced.
"""

import argparse
import json
import math
import random
import signal
import sys
import threading
import time
from argparse import Namespace
from pathlib import Path

ZERO_NM = 0.02  # below one MIT torque quantum (0.016 N m) plus margin
TRUTH_HZ = 100.0
HOLD_S = 1.5  # a fault stays injected this long
DETECT_GRACE_S = 3.0  # ...and up to this much longer while nothing reported it yet
TORQUE_BEFORE_NM = 0.3  # faults timed to zero torque are injected while this much flows
GAP_S = (2.0, 4.0)  # quiet time between two faults


def fault_list(config: dict) -> list[dict]:
    """Every fault: how to inject and clear it, what detects it, its zero-torque bound."""
    driver = config['motor_driver']
    period = 1.0 / driver['rate_hz']
    truth = 1.0 / TRUTH_HZ
    silent_bound = max(driver['silent_timeout_s'] + period, 0.1) + truth  # + firmware timeout
    faults = [{'name': f'silent motor {m}', 'mock': {'fault_silent_motor': m},
               'clear': {'fault_silent_motor': 0}, 'detect': ('driver_error', 'silent'),
               'zero_bound_s': silent_bound, 'latched': True} for m in (1, 2, 3, 4)]
    faults += [{'name': f'motor error {c}', 'mock': {'fault_error_motor': 3,
                                                     'fault_error_code': c},
                'clear': {'fault_error_motor': 0}, 'detect': ('driver_error', f'error {c}'),
                'zero_bound_s': 2 * period + truth, 'latched': True} for c in range(1, 7)]
    faults += [
        {'name': 'sensor stall (hand)', 'mock': {'fault_sensor_stall': 'hand'},
         'clear': {'fault_sensor_stall': ''}, 'detect': ('diag', 'ft_sensor: hand', 'stale')},
        {'name': 'sensor saturation (elbow)', 'mock': {'fault_sensor_saturate': 'elbow'},
         'clear': {'fault_sensor_saturate': ''},
         'detect': ('diag', 'ft_sensor: elbow', 'saturation')},
        {'name': 'garbage frames and packets', 'mock': {'fault_garbage': True},
         'clear': {'fault_garbage': False}, 'detect': ('counter', 'malformed')},
        {'name': 'controller killed', 'kill': 'controller',
         'detect': ('counter', 'stale_cycles'),
         'zero_bound_s': driver['command_timeout_s'] + period + truth},
        {'name': 'observer killed', 'kill': 'momentum_observer',
         # no friction feed-forward; the admittance, without external torque, may also stop
         # its reference (then the controller fades to zero torque)
         'detect': ('diag', 'controller: control', 'no fresh /exo/observer/friction',
                    'no fresh /exo/reference')},
        {'name': 'teleop link loss', 'kill': 'remote_sim', 'detect': ('counter', 'link_losses'),
         'feedback_bound_s': config['teleop_bridge'].get('link_timeout_s', 0.1) + 0.05 + truth},
        {'name': 'NaN command (outside publisher)', 'publish': 'nan_command',
         'detect': ('counter', 'commands_rejected')},
        {'name': 'wrong-frame wrench (outside publisher)', 'publish': 'wrong_frame_wrench',
         'detect': ('counter', 'rejected_wrenches')},
        {'name': 'bad parameter at run time', 'parameter': ('motor_driver', 'torque_limit_nm',
                                                            60.0),
         'detect': ('refused',)},
    ]
    return faults


class World:
    """The bench's rclpy node: truth, diagnostics, feedback torque; services and parameters."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        self.node = rclpy.create_node('bench_faults')
        self.lock = threading.Lock()
        self.truth = []  # (stamp s, max |tau|)
        self.diag = {}  # status name -> (level, message, values)
        self.errors = []  # (receipt s, 'name: message') of motor_driver ERRORs
        self.counters = {}  # 'status/key' -> int, the newest
        self.node.create_subscription(JointState, '/mock/truth/joint_states', self._on_truth,
                                      1000)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 200)
        self.command_pub = self.node.create_publisher(JointState, '/exo/command', 10)
        self.wrench_pub = self.node.create_publisher(WrenchStamped, '/exo/ft/hand', 10)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def _on_truth(self, msg):
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        with self.lock:
            self.truth.append((t, max(abs(x) for x in msg.effort)))

    def _on_diag(self, msg):
        now = time.time()
        with self.lock:
            for st in msg.status:
                values = {v.key: v.value for v in st.values}
                self.diag[st.name] = (st.level, st.message, values)
                if st.name.startswith('motor_driver') and st.level == b'\x02':
                    self.errors.append((now, f'{st.name}: {st.message}'))
                for key, value in values.items():
                    if value.lstrip('-').isdigit():
                        self.counters[f'{st.name}/{key}'] = int(value)

    def counter(self, word: str) -> int:
        with self.lock:
            return sum(v for k, v in self.counters.items() if k.endswith(word) or
                       k.split('/')[1].startswith(word))

    def trigger(self, service: str, timeout_s=5.0):
        from std_srvs.srv import Trigger
        client = self.node.create_client(Trigger, service)
        try:
            if not client.wait_for_service(timeout_sec=timeout_s):
                return False, 'not available'
            future = client.call_async(Trigger.Request())
            end = time.monotonic() + timeout_s
            while not future.done() and time.monotonic() < end:
                time.sleep(0.01)
            return (future.result().success, future.result().message) if future.done() \
                else (False, 'no answer')
        finally:
            self.node.destroy_client(client)

    def set_params(self, node_name: str, values: dict, timeout_s=5.0):
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient
        client = AsyncParameterClient(self.node, node_name)
        if not client.wait_for_services(timeout_sec=timeout_s):
            return [(False, 'no parameter services')]
        future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        end = time.monotonic() + timeout_s
        while not future.done() and time.monotonic() < end:
            time.sleep(0.01)
        if not future.done():
            return [(False, 'no answer')]
        return [(r.successful, r.reason) for r in future.result().results]

    def publish_bad(self, what: str, seconds: float = 0.5):
        from geometry_msgs.msg import WrenchStamped
        from sensor_msgs.msg import JointState
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if what == 'nan_command':
                msg = JointState(name=['shoulder_1', 'shoulder_2', 'shoulder_3', 'elbow'],
                                 effort=[math.nan, 1.0, 1.0, 1.0])
                msg.header.stamp = self.node.get_clock().now().to_msg()
                self.command_pub.publish(msg)
            else:
                msg = WrenchStamped()
                msg.header.stamp = self.node.get_clock().now().to_msg()
                msg.header.frame_id = 'exo_base'  # not hand_ft
                msg.wrench.force.z = 50.0
                self.wrench_pub.publish(msg)
            time.sleep(0.01)

    def zero_time(self, t0: float, until: float) -> float | None:
        """Seconds from t0 to the first truth sample with zero torque, or None."""
        with self.lock:
            for t, tau in self.truth:
                if t0 < t <= until and tau < ZERO_NM:
                    return t - t0
        return None


    def torque_flows(self, since: float) -> bool:
        with self.lock:
            return any(t > since and tau > TORQUE_BEFORE_NM for t, tau in self.truth[-50:])

    def close(self):
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.node.destroy_node()


def start_session(out: Path, settings: list[str]):
    """The processes of the campaign's session; returns (config, children, argv by name)."""
    from exo_teleop.tools import bringup
    config = bringup.load_config(str(bringup.config_path('bringup.yaml')))
    bringup.apply_overrides(config, [
        f'mock_hardware.truth_rate_hz={TRUTH_HZ}', 'mock_hardware.scenario=sinusoid',
        'controller.mode=pd_mo', f'recorder.output={out / "bag"}',
        # the follower starts inside a soft wall: a small, steady feedback torque that the
        # link loss must fade out
        'remote_sim.wall_point_m=[0.0, 0.0, 10.0]', 'remote_sim.wall_normal=[0.0, 0.0, -1.0]',
        'remote_sim.wall_stiffness_n_m=0.2', 'remote_sim.rate_hz=100.0', *settings])
    args = Namespace(mode='pd_mo', scenario='sinusoid', record=str(out / 'bag'), compose=False,
                     executor=None, reference='admittance', teleop='sim', lockstep=False,
                     topology='loop', recorder='inprocess', at=[])
    names = bringup.plan(args, config)
    bringup.configure_teleop(args, config)
    params = out / 'params.yaml'
    bringup.write_params(config, params)
    ros_args = ['--ros-args', '--params-file', str(params)]
    py = [sys.executable, '-m']
    outside = ('mock_hardware', 'controller', 'momentum_observer', 'remote_sim')
    loop_nodes = [n for n in bringup.loop_members(args, names) if n not in outside]
    argv = {name: py + [f'exo_teleop.nodes.{name}'] + ros_args for name in outside}
    argv['compose'] = py + ['exo_teleop.nodes.compose', '--topology', 'loop', '--executor',
                            bringup.LOOP_EXECUTOR, '--nodes', ','.join(loop_nodes)] + ros_args
    envs = {'remote_sim': bringup.remote_sim_env()}
    children = {}
    for name in ('mock_hardware', 'compose', 'controller', 'momentum_observer', 'remote_sim'):
        children[name] = bringup.Child(name, argv[name], out / f'{name}.log', env=envs.get(name))
    return config, children, argv, envs


def restart(children, argv, envs, name, out: Path, incarnation: int):
    from exo_teleop.tools import bringup
    children[name] = bringup.Child(name, argv[name], out / f'{name}.{incarnation}.log',
                                   env=envs.get(name))


def engage(world: World, timeout_s: float = 20.0) -> bool:
    """Enable the motors and the admittance; True once torque flows."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        ok, _ = world.trigger('/motor_driver/enable')
        if ok:
            world.trigger('/admittance/enable')
            since = time.time()
            t_end = time.monotonic() + 5.0
            while time.monotonic() < t_end:
                if world.torque_flows(since):
                    return True
                time.sleep(0.05)
        time.sleep(0.5)
    return False


def detected(world: World, fault: dict, t0: float, before: dict) -> bool:
    kind = fault['detect'][0]
    if kind == 'driver_error':
        return any(t >= t0 - 0.1 and fault['detect'][1] in text for t, text in world.errors)
    if kind == 'diag':
        level, message, _ = world.diag.get(fault['detect'][1], (b'\x00', '', {}))
        return level != b'\x00' and any(w in message for w in fault['detect'][2:])
    if kind == 'counter':
        return world.counter(fault['detect'][1]) > before.get(fault['detect'][1], 0)
    return False


def inject(world, children, argv, envs, fault, out, counts) -> dict:
    """One injection: inject, watch, clear, recover. Returns its record."""
    word = fault['detect'][1] if fault['detect'][0] == 'counter' else None
    before = {word: world.counter(word)} if word else {}
    if 'zero_bound_s' in fault:  # time to zero only means something if torque flows
        end = time.monotonic() + 10.0
        while time.monotonic() < end and not world.torque_flows(time.time() - 0.05):
            time.sleep(0.01)
    t0 = time.time()
    refused = None
    if 'mock' in fault:
        world.set_params('mock_hardware', fault['mock'])
    elif 'kill' in fault:
        children[fault['kill']].proc.send_signal(signal.SIGKILL)
    elif 'publish' in fault:
        threading.Thread(target=world.publish_bad, args=(fault['publish'], HOLD_S),
                         daemon=True).start()
    elif 'parameter' in fault:
        node, name, value = fault['parameter']
        refused = world.set_params(node, {name: value})[0]
    seen = False
    hold_end = time.monotonic() + HOLD_S
    end = hold_end + DETECT_GRACE_S
    while time.monotonic() < end and not seen:
        seen = (refused is not None and not refused[0]) or detected(world, fault, t0, before)
        time.sleep(0.02)
    time.sleep(max(hold_end - time.monotonic(), 0.0))
    until = time.time()
    record = {'fault': fault['name'], 't_s': t0, 'detected': bool(seen)}
    if 'zero_bound_s' in fault:
        record['zero_s'] = world.zero_time(t0, until)
        record['zero_bound_s'] = fault['zero_bound_s']
    if 'feedback_bound_s' in fault:  # from the bag, after the run (feedback_zero_times)
        record['zero_bound_s'] = fault['feedback_bound_s']
    # clear and recover
    if 'clear' in fault:
        world.set_params('mock_hardware', fault['clear'])
    if 'kill' in fault:
        children[fault['kill']].proc.wait(timeout=10)
        counts[fault['kill']] = counts.get(fault['kill'], 0) + 1
        restart(children, argv, envs, fault['kill'], out, counts[fault['kill']])
        time.sleep(3.0)  # its start-up (imports, discovery)
    record['recovered'] = engage(world)
    record['until_s'] = time.time()
    return record


def summarize(records: list[dict], faults: list[dict]) -> list[dict]:
    rows = []
    for fault in faults:
        mine = [r for r in records if r['fault'] == fault['name']]
        zeros = sorted(r['zero_s'] for r in mine if r.get('zero_s') is not None)
        row = {'fault': fault['name'], 'injected': len(mine),
               'detected': sum(r['detected'] for r in mine),
               'recovered': sum(r['recovered'] for r in mine)}
        if 'zero_bound_s' in fault or 'feedback_bound_s' in fault:
            row['zero_bound_ms'] = 1e3 * fault.get('zero_bound_s', fault.get('feedback_bound_s'))
            row['zero_n'] = len(zeros)
            if zeros:
                row['zero_p50_ms'] = 1e3 * zeros[len(zeros) // 2]
                row['zero_max_ms'] = 1e3 * zeros[-1]
        rows.append(row)
    return rows


def feedback_zero_times(bag: Path, records: list[dict], faults: list[dict]) -> None:
    """Link loss: seconds from the injection to the first zero /teleop/feedback_torque in the
    bag (the bridge publishes it at every joint state; the bench does not subscribe it, so
    that watching costs the loop nothing)."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from exo_teleop.bag.reader import read_messages
    names = {f['name'] for f in faults if 'feedback_bound_s' in f}
    mine = [r for r in records if r['fault'] in names]
    if not mine:
        return
    samples = [(m.log_time_ns * 1e-9, max(abs(x) for x in deserialize_message(
        m.data, JointState).effort)) for m in read_messages(bag, ['/teleop/feedback_torque'])]
    for r in mine:
        r['zero_s'] = next((t - r['t_s'] for t, tau in samples
                            if r['t_s'] < t <= r['until_s'] and tau < 1e-6), None)


def bag_counts(bag: Path) -> dict:
    """Messages per topic, from the bag's rosbag2 metadata.yaml (written at close)."""
    import yaml
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return {t['topic_metadata']['name']: t['message_count']
            for t in meta['topics_with_message_count']}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=600.0)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--out', default='out/bench_faults')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                        help='override a parameter of config/bringup.yaml, repeatable')
    args = parser.parse_args()
    import rclpy
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    rng = random.Random(args.seed)
    config, children, argv, envs = start_session(out, args.set)
    faults = fault_list(config)
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    world = World()
    records, kills = [], {}
    crashes = []
    t_start = time.time()
    try:  # Ctrl-C ends the campaign early, with the table of what it did
        time.sleep(5.0)
        if not engage(world, 60.0):
            sys.stderr.write('bench_faults: the session never produced torque\n')
            return 1
        order = []
        while time.time() - t_start < args.duration:
            if not order:
                order = rng.sample(faults, len(faults))
            fault = order.pop()
            time.sleep(rng.uniform(*GAP_S))
            for name, child in children.items():
                if not child.alive():
                    crashes.append(f'{name} exited with {child.proc.returncode}')
            records.append(inject(world, children, argv, envs, fault, out, kills))
            sys.stderr.write(json.dumps(records[-1]) + '\n')
    except KeyboardInterrupt:
        sys.stderr.write('bench_faults: interrupted, stopping the session\n')
    finally:
        world.trigger('/motor_driver/disable')
        driver_diag = dict(world.diag.get('motor_driver: loop', (None, None, {}))[2])
        errors = list(world.errors)
        world.close()
        rclpy.shutdown()
        for name in ('remote_sim', 'controller', 'momentum_observer', 'compose',
                     'mock_hardware'):
            code = children[name].stop(grace_s=10.0)
            if code not in (0, -signal.SIGINT, 130):
                crashes.append(f'{name} exit code {code} at shutdown')
    for log in out.glob('*.log'):
        if 'Traceback' in log.read_text(errors='replace'):
            crashes.append(f'traceback in {log.name}')
    windows = [(r['t_s'] - 0.1, r['until_s']) for r in records
               if r['fault'].startswith(('silent', 'motor error'))]
    false_faults = [text for t, text in errors
                    if not any(a <= t <= b + 1.0 for a, b in windows)]
    bag = bag_counts(out / 'bag')
    feedback_zero_times(out / 'bag', records, faults)
    published = int(driver_diag.get('states_published', '0') or 0)
    rows = summarize(records, faults)
    result = {'duration_s': time.time() - t_start, 'injections': len(records), 'rows': rows,
              'crashes': crashes, 'false_faults': false_faults,
              'joint_states_published': published,
              'joint_states_in_bag': bag.get('/exo/joint_states', 0), 'records': records,
              'driver_errors': [text for _, text in errors][:100]}
    (out / 'result.json').write_text(json.dumps(result, indent=1))
    sys.stdout.write(f'\nfault campaign: {result["duration_s"]:.0f} s, {len(records)} injections '
                     f'(seed {args.seed})\n\n| fault | injected | detected | zero torque p50 / '
                     'max ms (bound) | recovered |\n|---|---|---|---|---|\n')
    for r in rows:
        zero = '-'
        if 'zero_bound_ms' in r:
            zero = (f'{r.get("zero_p50_ms", math.nan):.0f} / {r.get("zero_max_ms", math.nan):.0f}'
                    f' ({r["zero_bound_ms"]:.0f}; {r["zero_n"]} of {r["injected"]})')
        sys.stdout.write(f'| {r["fault"]} | {r["injected"]} | {r["detected"]} | {zero} | '
                         f'{r["recovered"]} |\n')
    sys.stdout.write(f'\ncrashes: {crashes or "none"}; false faults: {false_faults or "none"}; '
                     f'joint states: {published} published by the driver, '
                     f'{result["joint_states_in_bag"]} in the bag\n')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
