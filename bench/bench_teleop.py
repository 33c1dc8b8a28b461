"""Teleoperation round trip through each link, in one run and one harness, on loopback with
no added delay:
- `dds`: today's DDS link (the bridge's link process, remote_sim on the next domain);
- `zenoh`: the Zenoh link, mutual TLS through `exo-teleop link router`, every sample
  proven and checked; remote_sim is the follower's end of the link (`remote: zenoh`);
- `zenoh-graph`: the same, with the follower's end as a robot without the project's code in
  its nodes has it: `teleop_link --side follower` beside remote_sim on that host's graph;
- `zenoh-direct`: the Zenoh link without a router (config/zenoh/follower-direct.json5):
  remote_sim's end listens with mutual TLS and the access-control list, the bridge's link
  connects to it; every sample proven and checked. DDS's path on one host has no router
  either: this is the like-for-like row.
teleop_bridge and remote_sim run as processes at the priorities `bringup --teleop sim` gives
them (the bridge at the loop's SCHED_FIFO 50, remote_sim at 25, the router at 26, the
bridge's link at its link_priority 30); this process plays the exoskeleton at the loop's priority
(publishes /exo/joint_states at 500 Hz) and moves the hand 7 mm down, into the follower's
floor 0.1 mm below it, and out again every 50 ms. The follower weighs 10 g, so its own
motion adds about 1 ms. The joint state that moves the hand in is sent at a random phase
within its 2 ms tick (seeded, `--seed`): the feedback comes back on one of the harness's
ticks, so with the contact always on a tick every round trip would be a whole number of
ticks plus a constant, and two links whose times differ by less than a tick would land in
the same step or in neighbouring ones by the phase of the processes' timers alone.
The links take turns (`--rounds`, in a seeded random order each round), so that what else
the host does falls on each alike; each link's round trips are pooled over its rounds.

Round trip = first /teleop/feedback_torque with contact torque - the joint state that moved
the hand into the floor: exo -> bridge -> link -> (DDS, or Zenoh via the router) -> the
follower's side -> remote_sim -> back, plus one remote_sim tick and one bridge sample. A
contact with nothing back before the next one (100 ms) is missed: counted, and taken as 100
ms in the percentiles (left out, the worst contacts would vanish from the p99). Also:
feedback torques received per second, follower wrenches the bridge accepted per second (its
/diagnostics count: this process does not subscribe to them, it would cost the host ~1 kHz
of deserializing), the CPU of each process,
and for Zenoh the link's own in-band round trip (its ping, on /diagnostics). Each row also
keeps its rounds' own figures (`per_round`: the host's speed just before the turn, contacts,
p50, p99), and the table says in how many rounds a link's p99 was at or below the DDS link's
of the same round: the pooled p99 of 600 contacts is the sixth longest, which one stall of
the host during one turn decides. Each Zenoh row also has its pooled p99 minus the DDS
link's with a 95 % interval (p99_gap: a bootstrap that resamples each round's contacts
within the round), so that a gap the contacts cannot resolve shows as an interval
across zero. Asserts nothing.

Then, in the same rounds, the bare transports under the links (bench/teleop_transports.py:
two processes that send a pose's bytes back and forth, no bridge, no harness): DDS as the
DDS link's participant has it on one host, and the Zenoh link's ends with and without their
MACs.

The host's speed (exo_teleop/hostspeed.py) is recorded before each round and at the end.

Run: `python bench/bench_teleop.py [--duration 60] [--rounds 5] [--seed 1] [--transports
2000]` with env.sh sourced (or `make bench`); writes bench/results/bench_teleop.json.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from exo_teleop import hostspeed

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchlib  # noqa: E402
import teleop_transports  # noqa: E402

RATE_HZ = 500.0
LOOP_PRIORITY = 50  # the exoskeleton's loop and the bridge in it (bringup's thread_priority)
STEP_EVERY = 25  # samples (50 ms) between in and out
TICKS = os.sysconf('SC_CLK_TCK')
LINKS = ('dds', 'zenoh', 'zenoh-graph', 'zenoh-direct')


def postures():
    """(q outside, q 5 mm inside the floor, floor z) from the model."""
    from exo_teleop.core.model import ExoModel
    state = ExoModel().state()
    q_out = np.array([0.0, 0.3, 0.0, 0.6])

    def hand_z(q):
        return state.update(q, np.zeros(4), coriolis=False).frame_pose('hand')[2, 3]
    z0 = hand_z(q_out)
    dq = np.array([0.0, 0.0, 0.0, 1e-4])
    dz = (hand_z(q_out + dq) - z0) / 1e-4
    floor_z = z0 - 1e-4
    q_in = q_out + dq / 1e-4 * (-0.007 / dz)  # hand 7 mm lower: 5 mm into the floor
    return q_out, q_in, floor_z


def cpu_s(pid: int) -> float:
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return float('nan')
    return (int(fields[11]) + int(fields[12])) / TICKS


def process_pids(procs: dict) -> dict:
    """{label: pid} of every process of the run: this one (the harness), each started one,
    and the bridge's child (its link)."""
    out = {'harness': os.getpid()}
    for label, proc in procs.items():
        out[label] = proc.pid
        if label == 'bridge':
            for task in Path(f'/proc/{proc.pid}/task').iterdir():
                for child in (task / 'children').read_text().split():
                    out['bridge_link'] = int(child)
    return out


def start(kind: str, floor_z: float, tmp: Path, procs: dict) -> None:
    """Start the processes of one link into `procs` ({label: Popen}; filled as they start,
    so that the caller stops what did start)."""
    py = [sys.executable, '-m']
    sim = ['-p', f'wall_point_m:=[0.0, 0.0, {floor_z}]', '-p', 'wall_normal:=[0.0, 0.0, -1.0]',
           '-p', 'rate_hz:=1000.0', '-p', 'mass_kg:=0.01', '-p', 'damping_n_s_m:=6.0']
    bridge = ['-p', 'passivity:=false', '-p', 'fade_up_s:=0.001']
    from exo_teleop.realtime import fifo_preexec
    from exo_teleop.tools.bringup import REMOTE_SIM_PRIORITY, ROUTER_PRIORITY
    quiet = {'stdout': subprocess.DEVNULL, 'stderr': subprocess.DEVNULL}
    follower = dict(quiet, preexec_fn=fifo_preexec(REMOTE_SIM_PRIORITY))
    if kind == 'dds':
        from exo_teleop.tools.bringup import REMOTE_SIM_DOMAIN_OFFSET, remote_sim_env
        domain = (int(os.environ.get('ROS_DOMAIN_ID', '0')) + REMOTE_SIM_DOMAIN_OFFSET) % 233
        procs['remote_sim'] = subprocess.Popen(
            py + ['exo_teleop.nodes.remote_sim', '--ros-args', *sim], env=remote_sim_env(),
            **follower)
        bridge += ['-p', f'remote_domain_id:={domain}', '-p',
                   'remote_discovery_range:=LOCALHOST']
    else:
        from exo_teleop.link import deploy
        config = {'teleop_bridge': {'remote': 'zenoh'}}
        if kind == 'zenoh-direct':  # no router: remote_sim listens, the bridge's link connects
            endpoint = f'tls/127.0.0.1:{benchlib.free_port()}'
            out = deploy.make_direct_deployment(tmp / kind, endpoint, ['127.0.0.1', 'localhost'])
            config = {'teleop_bridge': {'zenoh_config': str(out / 'leader.json5')},
                      'remote_sim': {'zenoh_config': str(out / 'follower.json5')}}
        else:
            router = deploy.local_sim_link(config, tmp / kind)
            procs['router'] = subprocess.Popen(py + router, **dict(
                quiet, preexec_fn=fifo_preexec(ROUTER_PRIORITY)))
            time.sleep(1.0)
        follower_config = config['remote_sim']['zenoh_config']
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(
            (int(os.environ.get('ROS_DOMAIN_ID', '0')) + 1) % 233))
        if kind != 'zenoh-graph':  # remote_sim is the follower's end of the link itself
            sim += ['-p', 'remote:=zenoh', '-p', f'zenoh_config:={follower_config}']
        else:  # a robot's graph: teleop_link --side follower beside it
            procs['follower_link'] = subprocess.Popen(
                py + ['exo_teleop.nodes.teleop_link', '--transport', 'zenoh', '--side',
                      'follower', '--zenoh-config', follower_config], env=env, **follower)
        procs['remote_sim'] = subprocess.Popen(
            py + ['exo_teleop.nodes.remote_sim', '--ros-args', *sim], env=env, **follower)
        bridge += ['-p', 'remote:=zenoh', '-p',
                   f'zenoh_config:={config["teleop_bridge"]["zenoh_config"]}']
    procs['bridge'] = subprocess.Popen(
        py + ['exo_teleop.nodes.teleop_bridge', '--ros-args', *bridge], **quiet,
        preexec_fn=fifo_preexec(LOOP_PRIORITY))


class Contacts:
    """The round trip of each contact: from the joint state that moved the hand in to the
    first feedback torque with contact torque. It is awaited until the next contact begins
    (the hand goes in every WINDOW_S; it is out for the second half of that, and what comes
    back then is still this contact's: out of the floor the follower pushes nothing). A
    contact with no feedback by then is missed and counts as WINDOW_S (100 ms), the longest
    the bench can tell: a p99 there is a floor, not a measure. Times [s], monotonic."""

    WINDOW_S = 2 * STEP_EVERY / RATE_HZ

    def __init__(self):
        self.sent_s, self.rtt_s, self.missed = None, [], 0

    def begin(self, now_s: float) -> None:
        if self.sent_s is not None:  # the one before had nothing back
            self.missed += 1
            self.rtt_s.append(self.WINDOW_S)
        self.sent_s = now_s

    def feedback(self, now_s: float) -> None:
        if self.sent_s is not None:
            self.rtt_s.append(min(now_s - self.sent_s, self.WINDOW_S))
            self.sent_s = None

    def round_trips_ms(self) -> np.ndarray:
        return np.array(self.rtt_s) * 1e3


def measure(kind: str, duration_s: float, tmp: Path, rng: np.random.Generator) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from exo_teleop.nodes.common import joint_state
    q_out, q_in, floor_z = postures()
    from rclpy.executors import SingleThreadedExecutor

    from exo_teleop.realtime import promote_dds_threads, try_promote_thread
    node = rclpy.create_node(f"bench_teleop_{kind.replace('-', '_')}")
    executor = SingleThreadedExecutor()  # one, kept: rclpy.spin_once adds and removes the node
    executor.add_node(node)
    refused = []
    try_promote_thread(LOOP_PRIORITY, refused)
    promote_dds_threads(LOOP_PRIORITY, refused)
    procs = {}
    state = {'k': 0, 'inside': False, 'torques': 0, 'wrenches': [], 'link': {}}
    contacts = Contacts()

    def on_torque(msg):
        state['torques'] += 1
        if max(map(abs, msg.effort)) > 1e-3:
            contacts.feedback(time.monotonic())

    def on_diag(msg):
        for st in msg.status:
            if st.name == 'teleop_bridge: link':
                state['link'] = {v.key: v.value for v in st.values}
                if measuring:  # (monotonic s, follower wrenches the bridge accepted)
                    state['wrenches'].append((time.monotonic(), int(state['link']['wrenches'])))

    def tick():
        k = state['k'] = state['k'] + 1
        if k % STEP_EVERY == 0 and measuring:
            state['inside'] = not state['inside']
            if state['inside']:  # at a random phase within the tick (see the docstring)
                time.sleep(rng.uniform(0.0, 1.0 / RATE_HZ))
                contacts.begin(time.monotonic())
        q = q_in if state['inside'] else q_out
        pub.publish(joint_state(node.get_clock().now().to_msg(), q, [0.0] * 4, [0.0] * 4))
    pub = node.create_publisher(JointState, '/exo/joint_states', 10)
    node.create_subscription(JointState, '/teleop/feedback_torque', on_torque, 10)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    node.create_timer(1.0 / RATE_HZ, tick)
    measuring = False
    try:
        start(kind, floor_z, tmp, procs)
        end = time.monotonic() + 4.0
        while time.monotonic() < end:  # discovery, the follower settles at the first pose
            executor.spin_once(timeout_sec=0.01)
        measuring = True
        state['torques'] = 0
        pids = process_pids(procs)
        cpu0 = {label: cpu_s(pid) for label, pid in pids.items()}
        t0 = time.monotonic()
        while time.monotonic() - t0 < duration_s:
            executor.spin_once(timeout_sec=0.01)
        span = time.monotonic() - t0
        cpu = {label: (cpu_s(pid) - cpu0[label]) / span * 100.0 for label, pid in pids.items()}
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        for proc in reversed(list(procs.values())):
            proc.terminate()
            proc.wait(timeout=10)
    (t0_s, n0), (t1_s, n1) = state['wrenches'][0], state['wrenches'][-1]
    row = {'rtt_ms': contacts.round_trips_ms(), 'missed': contacts.missed,
           'feedback_hz': state['torques'] / span,
           'wrench_hz': (n1 - n0) / (t1_s - t0_s),
           'cpu_pct': cpu, 'fifo_refused': bool(refused)}
    if kind != 'dds':
        link = state['link']
        row['in_band_rtt_p50_ms'] = float(link.get('link_rtt_ms_p50', 'nan'))
        row['in_band_rtt_p99_ms'] = float(link.get('link_rtt_ms_p99', 'nan'))
        row['refused'] = {k: int(v) for k, v in link.items() if k.startswith('link_refused_')}
    return row


def fmt(value, spec='.2f') -> str:
    return '-' if value is None else format(value, spec)


def host_speed(record: dict) -> str:
    """How fast the host was (exo_teleop/hostspeed.py), if the record says."""
    speed = record.get('host_workload_ms')
    if not speed:
        return ''
    ms = speed['rounds']
    return (f'; the fixed workload of exo_teleop/hostspeed.py ran in {min(ms):.0f}-'
            f'{max(ms):.0f} ms around the rounds ({speed["quiet"]:.0f} ms when the host is quiet)')


def turn_speeds(row: dict) -> str:
    """The host's speed before each of a link's turns, as min-max [ms]."""
    ms = [t['workload_ms'] for t in row.get('per_round', ()) if t.get('workload_ms')]
    return f'{min(ms):.0f}-{max(ms):.0f}' if ms else '-'


def paired(row: dict, dds: dict | None) -> str:
    """In how many rounds the link's p99 was at or below the DDS link's of the same round
    (the two measured a minute apart at most, on a host whose speed changes)."""
    if dds is None or row is dds or 'per_round' not in row or 'per_round' not in dds:
        return '-'
    pairs = [(a.get('rtt_p99_ms'), b.get('rtt_p99_ms'))
             for a, b in zip(row['per_round'], dds['per_round'], strict=False)]
    pairs = [(a, b) for a, b in pairs if a is not None and b is not None]
    return f'{sum(a <= b for a, b in pairs)} of {len(pairs)}' if pairs else '-'


def p99_gap(rounds_ms: list, dds_rounds_ms: list, rng: np.random.Generator,
            reps: int = 2000) -> dict:
    """The link's pooled round-trip p99 minus the DDS link's [ms], and its 95 % interval by a
    bootstrap that resamples each round's contacts within that round (the two links of one
    round shared the host's speed then; the rounds stay as they were)."""
    def pooled_p99(rounds, draw):
        return float(np.percentile(np.concatenate([draw(r) for r in rounds]), 99))
    gap = pooled_p99(rounds_ms, lambda r: r) - pooled_p99(dds_rounds_ms, lambda r: r)

    def resample(r):
        return r[rng.integers(0, len(r), len(r))]
    gaps = [pooled_p99(rounds_ms, resample) - pooled_p99(dds_rounds_ms, resample)
            for _ in range(reps)]
    low, high = np.percentile(gaps, [2.5, 97.5])
    return {'ms': gap, 'low_ms': float(low), 'high_ms': float(high)}


def gap_text(row: dict) -> str:
    """'+4.5 (+1.2 to +8.1)': the p99 gap to DDS's and its interval, or '-'."""
    gap = row.get('p99_minus_dds')
    if gap is None:
        return '-'
    return f"{gap['ms']:+.1f} ({gap['low_ms']:+.1f} to {gap['high_ms']:+.1f})"


def contacts_text(row: dict) -> str:
    """'600', or '600 (3 missed)': a missed contact counts as Contacts.WINDOW_S."""
    missed = row.get('missed', 0)
    return f"{row['contacts']} ({missed} missed)" if missed else str(row['contacts'])


def table(record: dict) -> str:
    """The docs' table of a result (bench/results/bench_teleop.json)."""
    lines = [f"Round trip on loopback, {record['duration_s']:g} s per link in "
             f"{record.get('rounds', 1)} rounds, joint states at {record['rate_hz']:g} Hz, "
             f"remote_sim at 1 kHz ({benchlib.provenance(record)}){host_speed(record)}:", '',
             '| link | contacts | round trip p50 / p99 / max ms | feedback torque Hz | '
             'follower wrench Hz | CPU % per process | in-band round trip p50 / p99 ms | '
             'host workload ms before its turns | rounds with p99 <= dds\'s | '
             'p99 - dds\'s ms (95 % interval) |',
             '|---|---|---|---|---|---|---|---|---|---|']
    dds = next((r for r in record['rows'] if r['link'] == 'dds'), None)
    for r in record['rows']:
        cpu = ', '.join(f'{k} {v:.0f}' for k, v in r['cpu_pct'].items())
        in_band = (f"{fmt(r['in_band_rtt_p50_ms'])} / {fmt(r['in_band_rtt_p99_ms'])}"
                   if 'in_band_rtt_p50_ms' in r else '-')
        lines.append(f"| {r['link']} | {contacts_text(r)} | {fmt(r.get('rtt_p50_ms'))} / "
                     f"{fmt(r.get('rtt_p99_ms'))} / {fmt(r.get('rtt_max_ms'), '.1f')} | "
                     f"{r['feedback_hz']:.0f} | {r['wrench_hz']:.0f} | {cpu} | {in_band} | "
                     f"{turn_speeds(r)} | {paired(r, dds)} | {gap_text(r)} |")
    if 'transports' in record:
        bare = record['transports']
        lines += ['', teleop_transports.table(bare['rows'], bare['per_round'],
                                              record.get('rounds', 1))]
    return '\n'.join(lines)


def per_round(part: dict) -> dict:
    """One turn of a link: the host's speed just before it, its contacts and round trip."""
    rtt_ms = part['rtt_ms']
    out = {'workload_ms': part.get('workload_ms'), 'contacts': int(len(rtt_ms)),
           'missed': part['missed']}
    if len(rtt_ms):
        out.update(rtt_p50_ms=round(float(np.percentile(rtt_ms, 50)), 3),
                   rtt_p99_ms=round(float(np.percentile(rtt_ms, 99)), 3))
    return out


def pooled(kind: str, parts: list) -> dict:
    """One row from the rounds of a link: round trips pooled, rates and CPU averaged, and
    each round's own figures (per_round)."""
    turns = [per_round(p) for p in parts]
    rtt_ms = np.concatenate([p.pop('rtt_ms') for p in parts])
    row = {'link': kind, 'rounds': len(parts), 'contacts': int(len(rtt_ms)),
           'missed': sum(p['missed'] for p in parts), 'per_round': turns}
    if len(rtt_ms):
        row.update(rtt_p50_ms=float(np.percentile(rtt_ms, 50)),
                   rtt_p99_ms=float(np.percentile(rtt_ms, 99)), rtt_max_ms=float(rtt_ms.max()))
    for key in ('feedback_hz', 'wrench_hz'):
        row[key] = float(np.mean([p[key] for p in parts]))
    row['cpu_pct'] = {k: round(float(np.mean([p['cpu_pct'][k] for p in parts])), 1)
                      for k in parts[0]['cpu_pct']}
    if 'in_band_rtt_p50_ms' in parts[-1]:
        for key in ('in_band_rtt_p50_ms', 'in_band_rtt_p99_ms'):
            row[key] = float(np.mean([p[key] for p in parts]))
        row['refused'] = {k: sum(p['refused'][k] for p in parts) for k in parts[-1]['refused']}
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=60.0,
                        help='seconds measured per link, split over the rounds')
    parser.add_argument('--seed', type=int, default=1,
                        help='of the contacts\' phases within a tick')
    parser.add_argument('--rounds', type=int, default=5,
                        help='the links take turns this many times (the host\'s load then '
                             'falls on each alike)')
    parser.add_argument('--links', default=','.join(LINKS))
    parser.add_argument('--transports', type=int, default=2000, metavar='N',
                        help='round trips of each bare transport (teleop_transports.py), '
                             'split over the rounds; 0: none')
    args = parser.parse_args()
    kinds = args.links.split(',')
    unknown = sorted(set(kinds) - set(LINKS))
    if unknown:
        parser.error(f'--links: unknown {unknown}; choose from {",".join(LINKS)}')
    import rclpy
    rclpy.init()
    parts = {kind: [] for kind in kinds}
    bare = {kind: [] for kind in teleop_transports.TRANSPORTS} if args.transports else {}
    rng = np.random.default_rng(args.seed)
    workload_ms = []  # the host's speed before each round and at the end (hostspeed.py)
    try:
        with tempfile.TemporaryDirectory(prefix='bench_teleop_') as tmp:
            for _ in range(args.rounds):
                workload_ms.append(round(hostspeed.now_s() * 1e3, 1))
                for kind in map(str, rng.permutation(kinds)):  # none always first or last
                    out = Path(tempfile.mkdtemp(dir=tmp))  # a deployment of its own
                    speed_ms = round(hostspeed.now_s() * 1e3, 1)  # just before its turn
                    parts[kind].append(dict(measure(kind, args.duration / args.rounds, out,
                                                    rng), workload_ms=speed_ms))
                for kind in bare:
                    bare[kind].append(teleop_transports.measure(
                        kind, args.transports // args.rounds))
        workload_ms.append(round(hostspeed.now_s() * 1e3, 1))
    finally:
        rclpy.shutdown()
    rounds_ms = {kind: [p['rtt_ms'] for p in parts[kind]] for kind in kinds}
    rows = [pooled(kind, parts[kind]) for kind in kinds]
    if 'dds' in kinds and all(len(r) for r in rounds_ms['dds']):
        for row in rows:
            if row['link'] != 'dds' and all(len(r) for r in rounds_ms[row['link']]):
                row['p99_minus_dds'] = p99_gap(rounds_ms[row['link']], rounds_ms['dds'], rng)
    result = {'duration_s': args.duration, 'rounds': args.rounds, 'seed': args.seed,
              'rate_hz': RATE_HZ, 'rows': rows,
              'host_workload_ms': {'quiet': hostspeed.QUIET_S * 1e3, 'rounds': workload_ms}}
    if bare:
        result['transports'] = {
            'per_round': args.transports // args.rounds,
            'rows': [teleop_transports.pooled(kind, bare[kind]) for kind in bare]}
    path = benchlib.write('bench_teleop', result)
    print('\n' + table(benchlib.read('bench_teleop')))
    benchlib.update_docs('bench_teleop', table)
    print(f'\n{path}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
