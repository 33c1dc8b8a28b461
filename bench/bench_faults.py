"""Fault campaign: every fault the mock and the graph can produce, injected at random times
into long recorded sessions, with the time to zero torque taken from the mock's truth.

Two sessions (PHASES). `default`: config/bringup.yaml as the bringup runs it (mock hardware,
1 kHz, the real-time loop with motor_driver, ft_sensor, observer, controller, admittance,
teleop_bridge and the recorder in it, remote_sim behind the teleop link); every fault but the
two kills and the outside publishers. `apart`: the controller and the momentum observer as
processes of their own (so that they can be killed, and so that /exo/command and /exo/ft/hand
are on DDS for the outside publishers) and the driver at 250 Hz. The emulated devices run as
in the bringup (SCHED_FIFO 40, below the loop): at 60 they starved the normal processes, this
bench among them (minutes without a truth sample). The
bench is the outside world: it injects, watches /diagnostics, the mock's truth
(/mock/truth/joint_states at 100 Hz) and the feedback torque, then clears the fault, restarts
what it killed, re-enables the motors and checks that torque flows again. Faults set on the
mock are timed from when the mock applied them (its diagnostics), not from the bench's
request, and the torque's end by the mock's plant itself: the wall clock of the plant step at
which every |tau| fell below 0.02 N m (`torque_off_at_s` on its diagnostics; 1 ms steps, not
the 100 Hz truth topic, which a loaded host delivers late). Those edges and the loop's and the
plant's gaps are read from the bag's /diagnostics after the session (Timeline): the bench,
starved by its host, can miss a report live; the bag has every one. This bench runs
SCHED_FIFO BENCH_PRIORITY (the whole process), below the emulated devices, so that the loop
does not starve the watcher; remote_sim and the teleop link run at the bringup's priorities.

Per fault: injected, detected (the reaction docs/faults.md documents), time to zero torque
(p50 / max) against its documented bound, recovered; for each timed injection over its bound,
the longest cycle gap the loop (or the driver's thread) reported for that second. Also:
crashes (a child that died unasked, a traceback in a log), joint states missing from the bag
(the loop process's count against the bag's), false faults (a driver fault outside every
injected motor fault; a link loss the bench did not cause). Asserts nothing.

Run: `python bench/bench_faults.py [--duration 600] [--apart-duration 120] [--seed 0]` with
env.sh sourced; writes out/bench_faults/ (bags, logs, result.json with every record) and
bench/results/bench_faults.json (the table's figures), and rewrites the table in
docs/faults.md.
"""

import argparse
import itertools
import json
import math
import os
import random
import re
import signal
import sys
import threading
import time
from argparse import Namespace
from pathlib import Path

from exo_teleop.realtime import scheduling_of, try_promote_thread
from exo_teleop.tools.operator import Status
from exo_teleop.tools.supervisor import Supervisor

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchlib  # noqa: E402

TRUTH_HZ = 100.0
PLANT_STEP_S = 0.001  # the mock's plant rate (mock_hardware.rate_hz)
BENCH_PRIORITY = 20  # SCHED_FIFO of this bench's spin thread: below the mock, link and remote_sim
HOLD_S = 1.5  # a fault stays injected this long
DETECT_GRACE_S = 3.0  # ...and up to this much longer while nothing reported it yet
TORQUE_BEFORE_NM = 0.3  # faults timed to zero torque are injected while this much flows
GAP_S = (2.0, 4.0)  # quiet time between two faults
NO_STATUS = Status(0, '', {})  # a status not heard yet


def fault_list(config: dict) -> list[dict]:
    """Every fault: how to inject and clear it, what detects it, its zero-torque bound."""
    driver = config['motor_driver']
    period = 1.0 / driver['rate_hz']
    step = PLANT_STEP_S
    # the silent motor stops on its own CAN timeout, the others when the driver faults
    can_timeout = config['mock_hardware'].get('motor_can_timeout_s', 0.1)
    # each bound is a function of the driver's cycle and the emulator's plant step [s]: the
    # documented one at rate_hz and the mock's 1 kHz, and the same rule at the cycle the loop
    # and the step the plant actually kept when the fault came (score)
    def silent_bound(cycle, plant_step=step):
        return max(driver['silent_timeout_s'] + cycle, can_timeout) + plant_step

    def error_bound(cycle, plant_step=step):  # the reply with the code, read the next cycle,
        return 2 * cycle + plant_step  # zeros sent

    def watchdog_bound(cycle, plant_step=step):  # the last command, published before the
        return driver['command_timeout_s'] + 2 * cycle + plant_step  # kill, a cycle after it

    def link_bound(cycle, plant_step=step):  # the bridge's timeout and fade, from the joint
        return config['teleop_bridge'].get('link_timeout_s', 0.1) + 0.05 + 2 * cycle  # state
    faults = [{'name': f'silent motor {m}', 'mock': {'fault_silent_motor': m},
               'clear': {'fault_silent_motor': 0}, 'detect': ('driver_error', 'silent'),
               'zero_bound_s': silent_bound(period), 'bound_of': silent_bound, 'latched': True}
              for m in (1, 2, 3, 4)]
    # the code before the motor: set_parameters applies one parameter at a time, and the
    # motor would first report the previous injection's code
    faults += [{'name': f'motor error {c}', 'mock': {'fault_error_code': c,
                                                     'fault_error_motor': 3},
                'clear': {'fault_error_motor': 0}, 'detect': ('driver_error', f'error {c}'),
                'zero_bound_s': error_bound(period), 'bound_of': error_bound, 'latched': True}
               for c in range(1, 7)]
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
         'zero_bound_s': watchdog_bound(period), 'bound_of': watchdog_bound},
        {'name': 'observer killed', 'kill': 'momentum_observer',
         # no friction feed-forward; the admittance, without external torque, may also stop
         # its reference (then the controller fades to zero torque)
         'detect': ('diag', 'controller: control', 'no fresh /exo/observer/friction',
                    'no fresh /exo/reference')},
        {'name': 'teleop link loss', 'kill': 'remote_sim', 'detect': ('counter', 'link_losses'),
         'feedback_bound_s': link_bound(period), 'bound_of': link_bound},
        {'name': 'NaN command (outside publisher)', 'publish': 'nan_command',
         'detect': ('counter', 'commands_rejected')},
        {'name': 'wrong-frame wrench (outside publisher)', 'publish': 'wrong_frame_wrench',
         'detect': ('counter', 'rejected_wrenches')},
        {'name': 'bad parameter at run time', 'parameter': ('motor_driver', 'torque_limit_nm',
                                                            60.0),
         'detect': ('refused',)},
    ]
    return faults


class Timeline:
    """The session's timing as its /diagnostics told it: the mock's torque edges, the worst
    cycle gap and the rate of each 1 s window of the loop (or of the driver's own thread when
    no loop runs), and the plant's worst step gap, each keyed by when it was reported (the
    publisher's stamp when read from the bag; receipt when heard live)."""

    def __init__(self):
        self.torque_off_s = set()  # the mock's plant steps at which the torque stopped
        self.loop_gaps = []  # (s, the rt_loop's worst cycle gap [ms])
        self.driver_gaps = []  # (s, the driver thread's worst cycle gap [ms]; 0: no thread)
        self.plant_gaps = []  # (s, the mock plant's worst step gap [ms])
        self.loop_rates = []  # (s, the loop's or driver's rate in its window [Hz])
        self.counts = {}  # 'status/key' -> [(s, value)] of every integer value
        self.alarms = []  # (s, status name, level, message) of every report not OK
        self.link_lost_s = set()  # the bridge's link losses (wall clock)

    def add(self, t: float, name: str, values: dict, level: int = 0, message: str = '') -> None:
        """One status of a /diagnostics message reported at t."""
        if level:
            self.alarms.append((t, name, level, message))
        if name == 'teleop_bridge: link':
            self.link_lost_s.update(float(x) for x in values.get('link_lost_at_s', '').split())
        for key, value in values.items():
            if value.lstrip('-').isdigit():
                self.counts.setdefault(f'{name}/{key}', []).append((t, int(value)))
        if name == 'rt_loop: loop' and 'window_max_gap_ms' in values:
            self.loop_gaps.append((t, float(values['window_max_gap_ms'])))
        if name == 'motor_driver: loop' and 'thread_window_max_gap_ms' in values:
            self.driver_gaps.append((t, float(values['thread_window_max_gap_ms'])))
        if name in ('rt_loop: loop', 'motor_driver: loop'):
            for key in ('rate_hz', 'loop_rate_hz'):
                if float(values.get(key, 0.0)) > 0.0:
                    self.loop_rates.append((t, float(values[key])))
        if name == 'mock_hardware: plant':
            if 'plant_window_max_gap_ms' in values:
                self.plant_gaps.append((t, float(values['plant_window_max_gap_ms'])))
            self.torque_off_s.update(float(x) for x in values.get('torque_off_at_s', '').split())

    def zero_time(self, t0: float, until: float) -> float | None:
        """Seconds from t0 to the first plant step in (t0, until] at which the torque stopped
        on every joint (the mock's own edges, wall clock)."""
        return min((t - t0 for t in self.torque_off_s if t0 < t <= until), default=None)

    def worst_loop_gap_ms(self, since: float, until: float) -> float | None:
        """The longest cycle gap of the loop (the driver's thread where no loop runs: in the
        loop the driver has no thread and reports 0) reported between since and until + 1.2 s
        (its 1 s window ends after the event); None: no report then."""
        gaps = self.loop_gaps or self.driver_gaps
        return max((g for t, g in gaps if since <= t <= until + 1.2), default=None)

    def worst_plant_gap_ms(self, since: float, until: float) -> float | None:
        """The longest step gap of the mock's plant reported over the same time."""
        return max((g for t, g in self.plant_gaps if since <= t <= until + 1.2), default=None)

    def slowest_cycle_s(self, since: float, until: float) -> float | None:
        """The mean cycle [s] of the slowest loop window reported over the same time."""
        rate = min((r for t, r in self.loop_rates if since <= t <= until + 1.2), default=None)
        return None if rate is None else 1.0 / rate

    def _named(self, word: str):
        """The series of the counters whose key starts or ends with `word`."""
        for name, series in self.counts.items():
            key = name.partition('/')[2]
            if key.startswith(word) or key.endswith(word):
                yield series

    def counter(self, word: str) -> int:
        """The sum of the counters named `word` (_named), each over every incarnation of its
        node: a count that falls is a restarted node (the bench kills and restarts the
        controller and the observer) counting from 0 again."""
        total = 0
        for series in self._named(word):
            previous = 0
            for _, value in series:
                total += value - previous if value >= previous else value
                previous = value
        return total

    def counter_rose(self, word: str, since: float, until: float) -> bool:
        """Whether a counter named `word` went up from one report to the next within (since,
        until]: a restarted node's drop to 0 is not a rise, its counting on from there is (a
        first report above 0 included: it counted from 0)."""
        return any(since < t <= until and (value > previous or 0 < value < previous)
                   for series in self._named(word)
                   for (_, previous), (t, value) in itertools.pairwise(series))

    def alarmed(self, name: str, words: tuple[str, ...], since: float, until: float,
                level: int = 1) -> bool:
        """Whether a status named `name` (or starting with it and ':') reported at least
        `level` with one of `words` in its message within [since, until]."""
        return any(since <= t <= until and lv >= level and any(w in text for w in words)
                   and (n == name or n.startswith(name + ':'))
                   for t, n, lv, text in self.alarms)


def timeline_from_bag(bag: Path) -> Timeline | None:
    """The session's Timeline from its bag's /diagnostics (the recorder takes them from every
    process, each once), keyed by each message's stamp; None without the mock's plant status
    in it. A bench starved by its host can miss reports live; the bag has them all."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from exo_teleop.bag.reader import read_messages
    if not (bag / 'metadata.yaml').exists():
        return None
    timeline = Timeline()
    for m in read_messages(bag, ['/diagnostics']):
        msg = deserialize_message(m.data, DiagnosticArray)
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        for st in msg.status:
            timeline.add(stamp, st.name, {v.key: v.value for v in st.values},
                         level_of(st), st.message)
    return timeline if timeline.plant_gaps else None


def level_of(status) -> int:
    """A DiagnosticStatus's level as an int (rclpy gives a byte)."""
    return status.level[0] if isinstance(status.level, bytes) else int(status.level)


class World(Supervisor):
    """The bench's client of the session (tools/supervisor.py, the bringup's): with the
    truth, the loop's rates, a timeline of the diagnostics as heard live and the driver's
    errors with their stamps; publishers of bad input."""

    def __init__(self):
        from geometry_msgs.msg import WrenchStamped
        from sensor_msgs.msg import JointState
        self.lock = threading.Lock()
        self.truth = []  # (stamp s, max |tau|)
        self.timeline = Timeline()  # as heard live (the bag's is read after the session)
        self.driver_errors = []  # (stamp s, 'name: message') of each new motor_driver ERROR
        self._error_text = {}  # status name -> its current ERROR message (latched: repeated)
        self.loop_rates_hz = []  # the loop's own rate, once a second
        super().__init__('bench_faults', init=False)
        self.node.create_subscription(JointState, '/mock/truth/joint_states', self._on_truth,
                                      1000)
        self.command_pub = self.node.create_publisher(JointState, '/exo/command', 10)
        self.wrench_pub = self.node.create_publisher(WrenchStamped, '/exo/ft/hand', 10)

    def _on_truth(self, msg):
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        with self.lock:
            self.truth.append((t, max(abs(x) for x in msg.effort)))

    def on_diagnostics(self, msg):
        now = time.time()
        # when the node published it (a loaded host may deliver it late)
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        with self.lock:
            for st in msg.status:
                values = {v.key: v.value for v in st.values}
                if st.name == 'rt_loop: loop' and 'rate_hz' in values:
                    self.loop_rates_hz.append(float(values['rate_hz']))
                self.timeline.add(now, st.name, values, level_of(st), st.message)
                if st.name.startswith('motor_driver'):
                    text = st.message if level_of(st) == 2 else None
                    if text is not None and text != self._error_text.get(st.name):
                        self.driver_errors.append((stamp, f'{st.name}: {text}'))
                    self._error_text[st.name] = text

    def counter(self, word: str) -> int:
        """Timeline.counter, as heard live."""
        with self.lock:
            return self.timeline.counter(word)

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

    def mock_fault_changed_at(self, since: float, timeout_s: float = 2.5) -> float | None:
        """The mock's wall-clock stamp of its last fault change at or after `since` (from its
        1 Hz diagnostics), or None if none came within timeout_s."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with self.lock:
                values = self.diagnostics().get('mock_hardware: plant', NO_STATUS).values
            changed = float(values.get('fault_changed_at_s', 0.0))
            if changed >= since - 0.001:
                return changed
            time.sleep(0.05)
        return None

    def torque_flows(self, since: float) -> bool:
        with self.lock:
            return any(t > since and tau > TORQUE_BEFORE_NM for t, tau in self.truth[-50:])



def start_session(out: Path, settings: list[str], outside: tuple):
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
    loop_nodes = [n for n in bringup.loop_members(args, names) if n not in outside]
    argv = {name: py + [f'exo_teleop.nodes.{name}'] + ros_args for name in outside}
    argv['compose'] = py + ['exo_teleop.nodes.compose', '--topology', 'loop', '--executor',
                            bringup.LOOP_EXECUTOR, '--nodes', ','.join(loop_nodes)] + ros_args
    envs = {'remote_sim': bringup.remote_sim_env()}
    children = {}
    for name in ('mock_hardware', 'compose', *outside[1:]):  # stopped in reverse
        children[name] = bringup.Child(name, argv[name], out / f'{name}.log', env=envs.get(name),
                                       priority=priority_of(name))
    return config, children, argv, envs


def priority_of(name: str) -> int:
    """The SCHED_FIFO priority the bringup gives this child (0: normal)."""
    from exo_teleop.tools import bringup
    return bringup.REMOTE_SIM_PRIORITY if name == 'remote_sim' else 0


def restart(children, argv, envs, name, out: Path, incarnation: int):
    from exo_teleop.tools import bringup
    children[name] = bringup.Child(name, argv[name], out / f'{name}.{incarnation}.log',
                                   env=envs.get(name), priority=priority_of(name))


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
        return any(t >= t0 - 0.1 and fault['detect'][1] in text
                   for t, text in world.driver_errors)
    if kind == 'diag':
        level, message, _ = world.diagnostics().get(fault['detect'][1], NO_STATUS)
        return level != 0 and any(w in message for w in fault['detect'][2:])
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
        world.set_parameters('mock_hardware', fault['mock'])
    elif 'kill' in fault:
        children[fault['kill']].proc.send_signal(signal.SIGKILL)
    elif 'publish' in fault:
        threading.Thread(target=world.publish_bad, args=(fault['publish'], HOLD_S),
                         daemon=True).start()
    elif 'parameter' in fault:
        node, name, value = fault['parameter']
        refused = world.set_parameters(node, {name: value})[0]
    seen = False
    hold_end = time.monotonic() + HOLD_S
    end = hold_end + DETECT_GRACE_S
    while time.monotonic() < end and not seen:
        seen = (refused is not None and not refused[0]) or detected(world, fault, t0, before)
        time.sleep(0.02)
    time.sleep(max(hold_end - time.monotonic(), 0.0))
    until = time.time()
    record = {'fault': fault['name'], 't_s': t0, 'detected': bool(seen)}
    if 'mock' in fault:  # timed from when the emulated devices changed, not from the request
        changed = world.mock_fault_changed_at(t0)
        if changed is not None:
            record['request_to_change_ms'] = 1e3 * (changed - t0)
            t0 = record['t_s'] = changed
    record['until_s'] = until  # zero times are read after the session (zero_times)
    if fault['name'].startswith('silent'):  # the driver's own count, in on-schedule time
        counts = [int(m.group(1)) for t, text in list(world.driver_errors) if t >= t0 - 0.1
                  for m in [re.search(r'silent for (\d+) ms', text)] if m]
        record['silent_counted_ms'] = counts[0] if counts else None
        record['zero_bound_s'] = fault['zero_bound_s']
    if 'feedback_bound_s' in fault:  # from the bag, after the run (feedback_zero_times)
        record['zero_bound_s'] = fault['feedback_bound_s']
        record['feedback'] = True
    # clear and recover
    if 'clear' in fault:
        world.set_parameters('mock_hardware', fault['clear'])
    if 'kill' in fault:
        children[fault['kill']].proc.wait(timeout=10)
        counts[fault['kill']] = counts.get(fault['kill'], 0) + 1
        restart(children, argv, envs, fault['kill'], out, counts[fault['kill']])
        time.sleep(3.0)  # its start-up (imports, discovery)
    record['recovered'] = engage(world)
    record['recovered_s'] = time.time()
    return record


def zero_times(timeline: Timeline, records: list[dict], faults: list[dict]) -> None:
    """Time to zero torque of each timed injection, from the mock's plant edges (which reach
    the bench on its 1 Hz diagnostics, so read after the session), and the loop's worst cycle
    gap around it."""
    timed = {f['name'] for f in faults if 'zero_bound_s' in f}
    for r in records:
        if r['fault'] in timed:
            r['zero_s'] = timeline.zero_time(r['t_s'], r['until_s'])


def cycle_bounds(timeline: Timeline, records: list[dict], faults: list[dict],
                 period: float) -> None:
    """For each timed injection: the loop's worst gap and slowest window around it."""
    for r in records:
        if r.get('zero_s') is not None:
            end = r['t_s'] + r['zero_s']
            r['loop_gap_ms'] = timeline.worst_loop_gap_ms(r['t_s'], end)
            r['plant_gap_ms'] = timeline.worst_plant_gap_ms(r['t_s'], end)
            r['cycle_ms'] = 1e3 * (timeline.slowest_cycle_s(r['t_s'], end) or period)
    score(records, faults, period)


def score(records: list[dict], faults: list[dict], period: float) -> None:
    """Each timed injection's bound at the schedule the loop and the emulator kept: a rule
    reacts at its next check(s), and a check comes one cycle later, or one gap later when the
    loop stalled; the zero torque shows at the plant's next step, or one gap later when the
    emulator stalled. So the documented bound with its cycle and its plant step replaced by
    the longest gaps reported around it (records without a plant gap: one step)."""
    bound_of = {f['name']: f['bound_of'] for f in faults if 'bound_of' in f}
    for r in records:
        if r['fault'] in bound_of and r.get('zero_s') is not None:
            cycle = max(period, 1e-3 * r.get('cycle_ms', 0.0), 1e-3 * (r['loop_gap_ms'] or 0.0))
            step = max(PLANT_STEP_S, 1e-3 * (r.get('plant_gap_ms') or 0.0))
            r['bound_at_cycle_s'] = bound_of[r['fault']](cycle, step)


def gap_text(gap_ms) -> str:
    return '?' if gap_ms is None else f'{gap_ms:.0f}'


def summarize(records: list[dict], faults: list[dict]) -> list[dict]:
    rows = []
    for fault in faults:
        mine = [r for r in records if r['fault'] == fault['name']]
        zeros = sorted(r['zero_s'] for r in mine if r.get('zero_s') is not None)
        row = {'fault': fault['name'], 'injected': len(mine),
               'detected': sum(r['detected'] for r in mine),
               'recovered': sum(r['recovered'] for r in mine)}
        if 'zero_bound_s' in fault or 'feedback_bound_s' in fault:
            bound_s = fault.get('zero_bound_s', fault.get('feedback_bound_s'))
            row['zero_bound_ms'] = 1e3 * bound_s
            row['zero_n'] = len(zeros)
            if zeros:
                row['zero_p50_ms'] = 1e3 * zeros[len(zeros) // 2]
                row['zero_max_ms'] = 1e3 * zeros[-1]
            over = [r for r in mine if r.get('zero_s') is not None
                    and r['zero_s'] > r.get('bound_at_cycle_s', bound_s)]
            cycles = [r['cycle_ms'] for r in mine if 'cycle_ms' in r]
            if cycles:
                row['slowest_cycle_ms'] = max(cycles)
            row['over_bound'] = len(over)
            row['within_nominal'] = sum(z <= bound_s + 1e-9 for z in zeros)
            row['over_bound_loop_gaps_ms'] = [r.get('loop_gap_ms') for r in over]
            row['over_bound_plant_gaps_ms'] = [r.get('plant_gap_ms') for r in over]
            counted = [r['silent_counted_ms'] for r in mine if r.get('silent_counted_ms')]
            if counted:
                row['silent_counted_max_ms'] = max(counted)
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
    # stamped with the joint state it answers (the loop's read, wall clock): when the bridge
    # computed it, not when the recorder got to it
    samples = []
    for m in read_messages(bag, ['/teleop/feedback_torque']):
        msg = deserialize_message(m.data, JointState)
        samples.append((msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec,
                        max(abs(x) for x in msg.effort)))
    for r in mine:
        r['zero_s'] = next((t - r['t_s'] for t, tau in samples
                            if r['t_s'] < t <= r['until_s'] and tau < 1e-6), None)


def detections_from_timeline(timeline: Timeline, records: list[dict],
                             faults: list[dict]) -> None:
    """A fault the bench did not see live (a starved bench can miss the 1 Hz report, a
    restarted node's first report can come after the grace) that the bag's /diagnostics show
    within [t - 0.1, until + grace] counts as detected: its counter rose, its status reported
    the fault (a driver fault: a motor_driver status at ERROR naming it). The bag is the
    graph's own record. Marked `detected_in_bag`."""
    kinds = {f['name']: f['detect'] for f in faults}
    for r in records:
        kind, since, until = kinds[r['fault']], r['t_s'] - 0.1, r['until_s'] + DETECT_GRACE_S
        if r['detected']:
            continue
        if kind[0] == 'counter':
            seen = timeline.counter_rose(kind[1], since, until)
        elif kind[0] == 'driver_error':
            seen = timeline.alarmed('motor_driver', (kind[1],), since, until, level=2)
        elif kind[0] == 'diag':
            seen = timeline.alarmed(kind[1], kind[2:], since, until)
        else:
            seen = False
        if seen:
            r['detected'] = r['detected_in_bag'] = True


def score_from_record(out: Path, records: list[dict], faults: list[dict], period: float,
                      live: Timeline | None = None) -> tuple[str, Timeline | None]:
    """Detections the bench missed live, times to zero torque and their bounds, from the
    session's bag (`live`: the bench's own timeline, used where the bag has none).
    Returns where the timing came from ('bag', 'live' or 'none': records left as they are)
    and that timeline."""
    timeline = timeline_from_bag(out / 'bag')
    source = 'bag' if timeline is not None else 'live' if live is not None else 'none'
    timeline = timeline or live
    if timeline is None:
        return source, None
    detections_from_timeline(timeline, records, faults)
    zero_times(timeline, records, faults)
    feedback_zero_times(out / 'bag', records, faults)
    cycle_bounds(timeline, records, faults, period)
    return source, timeline


def follower_stalls(bag: Path, longer_than_s: float = 0.05) -> list[tuple[float, float]]:
    """(start, end) [wall s] of each gap longer than `longer_than_s` between two follower
    wrenches, by their stamps: remote_sim stamps each one when it publishes it, so a gap is
    one in the follower's own cycles (its host starved it), whatever the link did with them."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import deserialize_message

    from exo_teleop.bag.reader import read_messages
    stamps = []
    for m in read_messages(bag, ['/teleop/follower/wrench']):
        stamp = deserialize_message(m.data, WrenchStamped).header.stamp
        stamps.append(stamp.sec + 1e-9 * stamp.nanosec)
    stamps.sort()
    return [(a, b) for a, b in itertools.pairwise(stamps) if b - a > longer_than_s]


def link_losses_by_cause(timeline: Timeline, stalls: list[tuple[float, float]],
                         records: list[dict], link_timeout_s: float,
                         session_end_s: float = math.inf,
                         campaign_start_s: float = -math.inf) -> dict:
    """The link losses the bridge reported (`link_lost_at_s` on its /diagnostics) outside every
    injected one (from the kill to 1 s after its recovery), from the campaign's start (the
    session engaged) to the session's end (its shutdown stops the follower first), each told
    apart by whether the simulated follower
    itself stalled then (`stalls`, follower_stalls): `follower_starved` when a stall of at
    least 0.8 link_timeout_s overlaps the loss's last link_timeout_s (+- 0.1 s), else
    `unexplained` (its time). The stalls counted are those of the campaign outside the
    injected link losses (the bench killed the follower then)."""
    # from the kill to 1 s after the recovery: the restarted follower's first cycles too
    injected = [(r['t_s'] - 0.1, r.get('recovered_s', r['until_s']) + 1.0) for r in records
                if r['fault'] == 'teleop link loss']
    losses = sorted(t for t in timeline.link_lost_s if campaign_start_s <= t < session_end_s
                    and not any(a <= t <= b for a, b in injected))
    # the follower killed and restarted by the bench is not a stall of its host's
    stalls = [(start, end) for start, end in stalls
              if campaign_start_s <= end and start < session_end_s
              and not any(start < b and end > a for a, b in injected)]
    starved, unexplained = 0, []
    for t in losses:
        if any(end - start >= 0.8 * link_timeout_s and start <= t + 0.1
               and end >= t - link_timeout_s - 0.1 for start, end in stalls):
            starved += 1
        else:
            unexplained.append(round(t, 3))
    return {'not_injected': len(losses), 'follower_starved': starved,
            'unexplained': unexplained,
            'follower_stalls_ms': [round((end - start) * 1e3) for start, end in stalls]}


def false_faults_by_cause(bag: Path, false_faults: list[str]) -> dict:
    """Each false fault ('<unix s> s: <message>') told apart as docs/faults.md's starved
    rule does for the tests (tools/session_diagnostics): `starved` when the emulated motors
    themselves sent no reply for at least 0.8 of the silence the driver counted, by the
    mock's own reply-gap meter in the diagnostics around it (+- 1.5 s); else `driver`."""
    from exo_teleop.bag.reader import read_messages
    from exo_teleop.tools.session_diagnostics import read_session_diagnostics
    if not false_faults or not (bag / 'metadata.yaml').exists():
        return {'starved': [], 'driver': list(false_faults)}
    messages = read_messages(bag, ['/diagnostics'])
    out = {'starved': [], 'driver': []}
    for fault in false_faults:
        stamp, _, text = fault.partition(' s: ')
        t = float(stamp)
        diag = read_session_diagnostics(bag, t - 1.5, t + 1.5, messages)
        out['starved' if text in diag.starved_faults() else 'driver'].append(fault)
    return out


def compose_published(log: Path) -> dict:
    """Messages per topic that the loop process published (its last line at exit)."""
    for line in reversed(log.read_text(errors='replace').splitlines()):
        if line.startswith('compose: published '):
            return json.loads(line[len('compose: published '):])
    return {}


def bag_counts(bag: Path) -> dict:
    """Messages per topic, from the bag's rosbag2 metadata.yaml (written at close)."""
    import yaml
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return {t['topic_metadata']['name']: t['message_count']
            for t in meta['topics_with_message_count']}


# The two sessions of the campaign. Device, message, link and parameter faults run in the
# default session (config/bringup.yaml: the 1 kHz loop with the controller and the observer in
# it). Killing the controller or the observer needs them as processes of their own: at 1 kHz
# over DDS beside the SCHED_FIFO loop and emulator on 2 cores they fall 50-130 ms behind
# (measured: the driver then rejects their commands as stale), so that session runs the
# driver at 250 Hz, as config/demo.yaml does.
PHASES = {
    'default': {'outside': ('mock_hardware', 'remote_sim'), 'settings': [],
                'faults': lambda f: f.get('kill', 'remote_sim') == 'remote_sim'
                and 'publish' not in f},
    # the outside publishers too: in the loop, a topic that a composed node publishes is
    # taken from inside only (nodes/intra.py), so an outside NaN command or wrong-frame
    # wrench does not reach the loop at all; with the controller and the observer apart,
    # /exo/command and /exo/ft/hand are on DDS and the receivers must reject them
    'apart': {'outside': ('mock_hardware', 'controller', 'momentum_observer', 'remote_sim'),
              'settings': ['motor_driver.rate_hz=250.0', 'mock_hardware.ft_rate_hz=250.0'],
              'faults': lambda f: f.get('kill') in ('controller', 'momentum_observer')
              or 'publish' in f},
}


def run_phase(phase: str, duration_s: float, rng, out: Path, settings: list[str]) -> dict:
    """One session of the campaign: inject its faults for duration_s; its result."""
    import shutil

    import rclpy
    shutil.rmtree(out, ignore_errors=True)  # this bench's own output of an earlier run
    out.mkdir(parents=True)
    spec = PHASES[phase]
    config, children, argv, envs = start_session(
        out, [*spec['settings'], *settings], spec['outside'])
    faults = [f for f in fault_list(config) if spec['faults'](f)]
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    world = World()
    records, kills, crashes = [], {}, []
    t_start = time.time()
    interrupted = False
    link_losses_before = link_losses = 0
    campaign_start_s = t_start
    try:  # Ctrl-C ends the campaign early, with the table of what it did
        time.sleep(5.0)
        if not engage(world, 60.0):
            crashes.append('the session never produced torque')
        link_losses_before = world.counter('link_losses')
        campaign_start_s = time.time()
        order = []
        while not crashes and time.time() - t_start < duration_s:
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
        interrupted = True
    finally:
        session_end_s = time.time()  # from here the bench stops the session
        world.trigger('/motor_driver/disable')
        errors = list(world.driver_errors)
        link_losses = world.counter('link_losses') - link_losses_before
        rates = sorted(world.loop_rates_hz) or [math.nan]
        world.close()
        rclpy.shutdown()
        for name in reversed(list(children)):
            code = children[name].stop(grace_s=10.0)
            if code not in (0, -signal.SIGINT, 130):
                crashes.append(f'{name} exit code {code} at shutdown')
    for log in out.glob('*.log'):
        if 'Traceback' in log.read_text(errors='replace'):
            crashes.append(f'traceback in {log.name}')
    windows = [(r['t_s'] - 0.1, r['until_s']) for r in records
               if r['fault'].startswith(('silent', 'motor error'))]
    # one entry per fault: the driver reports it on each joint's status ('motor_driver:
    # <joint>: <fault>'), the fault without the status name
    false_faults = sorted({f'{t:.1f} s: {text.split(": ", 2)[-1]}' for t, text in errors
                           if not any(a <= t <= b + 1.0 for a, b in windows)})
    false_by_cause = false_faults_by_cause(out / 'bag', false_faults)
    bag = bag_counts(out / 'bag')
    timing_from, timeline = score_from_record(out, records, faults,
                                              1.0 / config['motor_driver']['rate_hz'],
                                              world.timeline)
    published = compose_published(out / 'compose.log').get('/exo/joint_states', 0)
    by_cause = link_losses_by_cause(timeline or world.timeline, follower_stalls(out / 'bag'),
                                    records, config['teleop_bridge'].get('link_timeout_s', 0.1),
                                    session_end_s, campaign_start_s)
    return {'phase': phase, 'rate_hz': config['motor_driver']['rate_hz'],
            'loop_rate_hz': {'p50': rates[len(rates) // 2], 'min': rates[0]},
            'duration_s': time.time() - t_start, 'injections': len(records),
            'campaign_start_s': campaign_start_s, 'session_end_s': session_end_s,
            'timing_from': timing_from,
            'rows': summarize(records, faults), 'crashes': crashes,
            'false_faults': false_faults, 'false_faults_by_cause': false_by_cause,
            'joint_states_published': published,
            'link_losses_not_injected': by_cause['not_injected'],
            'link_losses_follower_starved': by_cause['follower_starved'],
            'link_losses_counted': link_losses,
            'link_losses_reported_not_injected': by_cause,
            'bench_scheduling': scheduling_of(os.getpid()),
            'joint_states_in_bag': bag.get('/exo/joint_states', 0), 'records': records,
            'driver_errors': [text for _, text in errors][:100], 'interrupted': interrupted}


def false_fault_text(by_cause: dict | None, false_faults: list[str]) -> str:
    """'none', or the driver's and the starved emulator's, each with its faults."""
    if not false_faults:
        return 'none'
    if by_cause is None:
        return str(false_faults)
    return (f'{len(by_cause["driver"])} of the driver {by_cause["driver"] or ""}, '
            f'{len(by_cause["starved"])} with the emulated motors themselves silent '
            f'(the host starved the emulator) {by_cause["starved"] or ""}').replace('  ', ' ')


def link_cause_text(by_cause: dict | None) -> str:
    """' (reported: N, of them M the follower starved by the host; unexplained at ...)'."""
    if not by_cause:
        return ''
    text = (f' (reported: {by_cause["not_injected"]}, of them {by_cause["follower_starved"]} '
            'with the simulated follower stalled by the host')
    if by_cause['unexplained']:
        text += (f'; {len(by_cause["unexplained"])} unexplained, at '
                 f'{", ".join(f"{t:.1f}" for t in by_cause["unexplained"])} s')
    stalls = by_cause['follower_stalls_ms']
    return text + (f'; the follower stalled over 50 ms {len(stalls)} times, the longest '
                   f'{max(stalls)} ms)' if stalls else '; the follower never stalled over 50 ms)')


def print_table(results: list[dict], seed: int) -> None:
    total = sum(r['duration_s'] for r in results)
    sys.stdout.write(f'\nfault campaign: {total:.0f} s, '
                     f'{sum(r["injections"] for r in results)} injections '
                     f'({"rescored" if seed is None else f"seed {seed}"})\n\n'
                     '| session | fault | injected | detected | zero torque p50 / max ms '
                     '(bound; timed of injected; within the bound as stated; slowest cycle ms; '
                     'over its bound at the schedule kept: loop / plant gap ms) | recovered |\n'
                     '|---|---|---|---|---|---|\n')
    for result in results:
        session = f'{result["phase"]} ({result["rate_hz"]:.0f} Hz)'
        for r in result['rows']:
            zero = '-'
            if 'zero_bound_ms' in r and not r['zero_n']:
                zero = f'- (bound {r["zero_bound_ms"]:.0f}; none timed)'
            elif 'zero_bound_ms' in r:
                zero = (f'{r.get("zero_p50_ms", math.nan):.0f} / '
                        f'{r.get("zero_max_ms", math.nan):.0f} ({r["zero_bound_ms"]:.0f}; '
                        f'{r["zero_n"]} of {r["injected"]}; '
                        f'{r.get("within_nominal", "?")} of {r["zero_n"]}; '
                        f'{r.get("slowest_cycle_ms", math.nan):.2f}; over: {r["over_bound"]}'
                        + ''.join(f' {gap_text(g)}/{gap_text(h)}' for g, h in zip(
                            r['over_bound_loop_gaps_ms'],
                            r.get('over_bound_plant_gaps_ms', [None] * r['over_bound']),
                            strict=True)) + ')')
            if 'silent_counted_max_ms' in r:
                zero += f'; driver counted {r["silent_counted_max_ms"]} ms of silence (max)'
            sys.stdout.write(f'| {session} | {r["fault"]} | {r["injected"]} | {r["detected"]} '
                             f'| {zero} | {r["recovered"]} |\n')
    for result in results:
        sys.stdout.write(
            f'\n{result["phase"]}: {result["duration_s"]:.0f} s, the loop at '
            f'{result["loop_rate_hz"]["p50"]:.0f} Hz (median of its 1 s windows; slowest '
            f'{result["loop_rate_hz"]["min"]:.0f}); crashes: '
            f'{result["crashes"] or "none"}; false faults: '
            f'{false_fault_text(result.get("false_faults_by_cause"), result["false_faults"])}; '
            f'link losses not injected: {result["link_losses_not_injected"]}'
            f'{link_cause_text(result.get("link_losses_reported_not_injected"))}; '
            f'bench at {result["bench_scheduling"]}; '
            f'joint states: {result["joint_states_published"]} published by the loop process, '
            f'{result["joint_states_in_bag"]} in the bag\n')


RECORD_KEYS = ('phase', 'rate_hz', 'loop_rate_hz', 'duration_s', 'injections', 'rows',
               'link_losses_not_injected', 'link_losses_follower_starved',
               'joint_states_published', 'joint_states_in_bag', 'timing_from')


def bench_record(results: list[dict], seed: int) -> dict:
    """What bench/results/bench_faults.json keeps of a run: per session its figures and
    rows, the counts of crashes and false faults (the records stay in out/)."""
    phases = [dict({k: r.get(k) for k in RECORD_KEYS}, crashes=r['crashes'],
                   false_faults=len(r['false_faults'])) for r in results]
    return {'seed': seed, 'duration_s': round(sum(r['duration_s'] for r in results)),
            'phases': phases}


def table(record: dict) -> str:
    """The docs' table of a campaign (bench/results/bench_faults.json)."""
    lines = [f"Fault campaign, seed {record['seed']}, {record['duration_s']} s "
             f"({benchlib.provenance(record)}):", '',
             '| session | fault | injected | detected | zero torque p50 / max ms | bound ms '
             '| within it at the nominal rate | within it at the schedule kept | recovered |',
             '|---|---|---|---|---|---|---|---|---|']
    for phase in record['phases']:
        for r in phase['rows']:
            timed = 'zero_bound_ms' in r
            zero = (f"{r['zero_p50_ms']:.0f} / {r['zero_max_ms']:.0f}"
                    if timed and r.get('zero_n') else '-')
            bound = f"{r['zero_bound_ms']:.0f}" if timed else '-'
            nominal = f"{r['within_nominal']} of {r['zero_n']}" if timed else '-'
            kept = f"{r['zero_n'] - r['over_bound']} of {r['zero_n']}" if timed else '-'
            lines.append(f"| {phase['phase']} | {r['fault']} | {r['injected']} | "
                         f"{r['detected']} | {zero} | {bound} | {nominal} | {kept} | "
                         f"{r['recovered']} |")
    lines.append('')
    for phase in record['phases']:
        rate = phase['loop_rate_hz']
        lines.append(f"- {phase['phase']} ({phase['rate_hz']:g} Hz nominal): the loop at "
                     f"{rate['p50']:.0f} Hz (median of its 1 s windows, slowest "
                     f"{rate['min']:.0f}); {phase['injections']} injections; crashes "
                     f"{len(phase['crashes'])}; false driver faults {phase['false_faults']}; "
                     f"link losses not injected {phase['link_losses_not_injected']} (with the "
                     f"simulated follower stalled by the host: "
                     f"{phase.get('link_losses_follower_starved', '?')}); joint "
                     f"states {phase['joint_states_in_bag']} in the bag of "
                     f"{phase['joint_states_published']} published.")
    return '\n'.join(lines)


def without_joint(false_fault: str) -> str:
    """'<t> s: <joint>: <fault>' (an older result file's form) -> '<t> s: <fault>'."""
    from exo_teleop.core.tables import JOINT_NAMES
    stamp, _, text = false_fault.partition(' s: ')
    joint, _, rest = text.partition(': ')
    return f'{stamp} s: {rest}' if joint in JOINT_NAMES else false_fault


def rescore(path: Path, settings: list[str]) -> int:
    """The table of an earlier run's records, scored by this version's rules."""
    from exo_teleop.tools import bringup
    results = json.loads(path.read_text())
    for result in results:
        config = bringup.load_config(str(bringup.config_path('bringup.yaml')))
        bringup.apply_overrides(config, [*PHASES[result['phase']]['settings'], *settings])
        faults = [f for f in fault_list(config) if PHASES[result['phase']]['faults'](f)]
        period = 1.0 / config['motor_driver']['rate_hz']
        bag = path.parent / result['phase'] / 'bag'
        source, timeline = score_from_record(path.parent / result['phase'], result['records'],
                                             faults, period)
        if source == 'bag':
            result['timing_from'] = 'bag'
            result['link_losses_reported_not_injected'] = link_losses_by_cause(
                timeline, follower_stalls(bag), result['records'],
                config['teleop_bridge'].get('link_timeout_s', 0.1),
                result.get('session_end_s', math.inf), result.get('campaign_start_s', -math.inf))
        else:  # the live timing the run recorded
            score(result['records'], faults, period)
        result['rows'] = summarize(result['records'], faults)
        result['false_faults'] = sorted({without_joint(f) for f in result['false_faults']})
        result['false_faults_by_cause'] = false_faults_by_cause(bag, result['false_faults'])
    print_table(results, seed=None)
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=600.0,
                        help='seconds of the default session')
    parser.add_argument('--apart-duration', type=float, default=120.0,
                        help='seconds of the session with the controller and observer apart')
    parser.add_argument('--phase', choices=['all', *PHASES], default='all')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--out', default='out/bench_faults')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                        help='override a parameter of config/bringup.yaml, repeatable')
    parser.add_argument('--rescore', metavar='RESULT_JSON',
                        help='no session: score and print the records of an earlier run')
    args = parser.parse_args()
    if args.rescore:
        return rescore(Path(args.rescore), args.set)
    # the whole bench, DDS threads included (they inherit it): at normal scheduling the loop
    # and the emulator starved its subscriptions (no truth sample for minutes)
    try_promote_thread(BENCH_PRIORITY, [])
    out = Path(args.out).resolve()
    rng = random.Random(args.seed)
    durations = {'default': args.duration, 'apart': args.apart_duration}
    results = []
    for phase in PHASES if args.phase == 'all' else [args.phase]:
        results.append(run_phase(phase, durations[phase], rng, out / phase, args.set))
        if results[-1]['interrupted']:
            break
    out.mkdir(parents=True, exist_ok=True)
    (out / 'result.json').write_text(json.dumps(results, indent=1))
    print_table(results, args.seed)
    if args.phase == 'all' and not results[-1]['interrupted']:
        print(benchlib.write('bench_faults', bench_record(results, args.seed)))
        benchlib.update_docs('bench_faults', table)
    return 0 if all(not r['crashes'] for r in results) else 1


if __name__ == '__main__':
    raise SystemExit(main())
