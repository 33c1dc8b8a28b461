"""The full graph at 1 kHz (config/bringup.yaml, mock hardware in its own process): the
real-time loop topology (with each executor, with and without recording) against one
process per node, and lockstep speed. Asserts nothing; prints a table.

Loop rows: rate, busy time, lateness and state age at send come from the loop's own
diagnostics ('rt_loop: loop'), on time = cycles that started less than half a period late;
answered = commands received / joint states published (motor_driver diagnostics); CPU per
process from /proc. With recording, "missing" = messages the loop published (its counters)
minus those in the bag, for /exo/joint_states and /exo/command.
Separate rows: latency = command arrival at motor_driver - the stamp of the joint state it
answers (motor_driver.latency_log), as before this topology existed.
Where the time goes: after its figures are taken, the default recorded row is profiled for
PROFILE_S with py-spy (the loop process and the mock's, at once; samples of threads holding
the GIL, so CPU spent in Python and the C it calls, not waits), and each process's threads
and top functions (self time, the frame the sample was in) go into the table.

Run: `python bench/bench_loop.py [--duration 20]` with env.sh sourced (or `make bench`).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchlib  # noqa: E402
import outside_client  # noqa: E402

TICKS = os.sysconf('SC_CLK_TCK')


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process; nan once it is gone."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return float('nan')
    return (int(fields[11]) + int(fields[12])) / TICKS


def children(pid: int) -> dict[int, str]:
    """Every descendant of pid: {pid: label} (the module of its command line: compose,
    mock_hardware, remote_sim; the loop's teleop_link and bag writer `process`)."""
    out = {}
    for task in Path(f'/proc/{pid}/task').iterdir():
        for child in (task / 'children').read_text().split():
            cmd = Path(f'/proc/{child}/cmdline').read_bytes().split(b'\0')
            label = next((c.decode().rsplit('.', 1)[1] for c in cmd
                          if c.startswith(b'exo_teleop.')), '?')
            out[int(child)] = label
            out.update(children(int(child)))
    return out


def probe(stop: threading.Event, found: dict) -> None:
    """Collect the rt_loop and motor_driver diagnostics (an outside DDS subscriber)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_loop_probe', context=context)

    def on_diag(msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name == 'rt_loop: loop':
                found.setdefault('loop', []).append(values)
            elif status.name == 'motor_driver: loop':  # with when it was published
                values['stamp_s'] = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                found.setdefault('driver', []).append(values)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.shutdown(context=context)


def bag_counts(bag: Path) -> dict:
    from exo_teleop.bag.reader import read_messages
    counts = {}
    for m in read_messages(bag):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    return counts


PROFILE_S = 10.0  # py-spy's record of the default recorded row
PROFILE_TOP = 8  # functions per process in the table


def profile(pids: dict[int, str], seconds: float, out_dir: Path) -> dict:
    """py-spy on the loop process and the mock at once for `seconds`: {label: {'samples',
    'threads': {name: share %}, 'top': [[function, share %]]}} or {label: {'error': text}}."""
    import shutil
    spy = shutil.which('py-spy')
    if spy is None:
        return {'py-spy': {'error': 'not installed'}}
    out_dir.mkdir(parents=True, exist_ok=True)
    runs = {}
    for pid, label in pids.items():
        if label not in ('compose', 'mock_hardware'):
            continue
        raw = out_dir / f'profile_{label}.txt'
        runs[label] = (raw, subprocess.Popen(
            [spy, 'record', '--pid', str(pid), '--threads', '--gil', '--rate', '250',
             '--duration', str(int(seconds)), '--format', 'raw', '--output', str(raw)],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
    result = {}
    for label, (raw, proc) in runs.items():
        _, err = proc.communicate(timeout=seconds + 60)
        result[label] = (top_entries(raw.read_text()) if raw.exists() else
                         {'error': (err.strip().splitlines() or ['no output'])[-1]})
    return result


def top_entries(raw: str) -> dict:
    """py-spy's raw (collapsed) stacks -> samples, each thread's share and the functions with
    the most self time (the innermost frame of a sample), in % of the process's samples."""
    threads, leaves, total = {}, {}, 0
    for line in raw.splitlines():
        stack, _, count = line.rpartition(' ')
        if not stack or not count.isdigit():
            continue
        frames, n = stack.split(';'), int(count)
        total += n
        thread = frames[0].split(': ', 1)[-1]
        threads[thread] = threads.get(thread, 0) + n
        leaf = short_frame(frames[-1]) if len(frames) > 1 else thread
        leaves[leaf] = leaves.get(leaf, 0) + n
    share = {k: round(100.0 * v / max(total, 1), 1) for k, v in threads.items()}
    top = sorted(leaves.items(), key=lambda kv: -kv[1])[:PROFILE_TOP]
    return {'samples': total, 'threads': share,
            'top': [[name, round(100.0 * n / max(total, 1), 1)] for name, n in top]}


def short_frame(frame: str) -> str:
    """'Plant.step (exo_teleop/core/plant.py:105)' -> 'Plant.step (plant.py)'."""
    function, _, where = frame.partition(' (')
    return f"{function} ({where.rsplit('/', 1)[-1].split(':')[0]})" if where else function


CLIENT_FIND_S = 30.0  # at most: the clients count once their topics are found
LOGS = Path('out/bench_loop')  # each row's bringup logs, kept for a look afterwards
PROFILED = 'default, record inprocess (default)'  # the row with py-spy's profile


def session(tmp: Path, label: str, extra: list[str], duration: float, config: str,
            clients: int = 0, profile_s: float = 0.0) -> dict:
    """One bringup of `duration` s after a 2 s warm-up (and the outside clients' start);
    figures of the steady part; then, with profile_s, py-spy's profile (profile)."""
    log = tmp / f'latency_{label}.npy'
    argv = [sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup', '--config', config,
            '--duration', str(duration + 3.0 + (CLIENT_FIND_S + 5.0 if clients else 0.0)
                              + (profile_s + 5.0 if profile_s else 0.0)),
            '--log-dir', str(LOGS / f'logs_{label}'),
            '--set', f'motor_driver.latency_log={log}', *extra]
    found, stop = {}, threading.Event()
    thread = threading.Thread(target=probe, args=(stop, found), daemon=True)
    thread.start()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if 'motors enabled' in line:
            break
    time.sleep(2.0)
    outside = outside_client.start(clients, CLIENT_FIND_S)
    outside_client.wait_counting(outside)
    pids = children(proc.pid)
    cpu0 = {p: cpu_s(p) for p in pids}
    t0 = time.monotonic()
    n_loop0 = len(found.get('loop', []))
    n_driver0 = len(found.get('driver', []))
    time.sleep(duration)
    cpu = {pids[p]: 100.0 * (cpu_s(p) - cpu0[p]) / (time.monotonic() - t0) for p in pids}
    spent = profile(pids, profile_s, LOGS / f'logs_{label}') if profile_s else None
    client_hz = [c['hz'] for c in outside_client.stop(outside)]
    loop = found.get('loop', [])[n_loop0:]
    n_driver = len(found.get('driver', []))
    driver = list(found.get('driver', []))
    steady = driver[n_driver0:n_driver]
    lines += proc.stdout.readlines()
    proc.wait(timeout=60)
    stop.set()
    thread.join(timeout=5)
    row = {'label': label, 'cpu_pct': cpu, 'clients': clients}
    if spent is not None:
        row['profile'] = spent
    if client_hz:  # per topic, the slowest client's rate
        row['client_hz'] = {t: min(c.get(t, 0.0) for c in client_hz) for t in client_hz[0]}
    if loop:
        f = {k: np.array([float(v[k]) for v in loop]) for k in loop[0] if k != 'scheduling'}
        cycles = f['cycles'][-1] - f['cycles'][0] + 1e-9
        late = f['late_cycles'][-1] - f['late_cycles'][0]
        row.update(rate_hz=float(np.median(f['rate_hz'])),
                   busy_p50_ms=float(np.median(f['busy_p50_ms'])),
                   busy_p99_ms=float(np.median(f['busy_p99_ms'])),
                   cpu_p50_ms=float(np.median(f['cpu_p50_ms'])),
                   age_p50_ms=float(np.median(f['state_age_p50_ms'])),
                   age_p99_ms=float(np.median(f['state_age_p99_ms'])),
                   on_time_pct=100.0 * (1.0 - late / cycles),
                   overruns=int(f['overruns'][-1] - f['overruns'][0]),
                   max_gap_ms=float(f['max_gap_ms'][-1]))
    elif driver:
        row.update(rate_hz=float(np.median([float(d['loop_rate_hz']) for d in driver][2:-1]
                                           or [np.nan])))
    latency = np.load(log) * 1e3 if log.exists() else np.array([])
    if len(latency):
        row.update(latency_p50_ms=float(np.percentile(latency, 50)),
                   latency_p99_ms=float(np.percentile(latency, 99)))
    if len(steady) >= 2:  # joint states published per second (a state per new reply), over
        # the diagnostics' own stamps (a starved executor publishes them late, not at 2 Hz)
        row['states_hz'] = (int(steady[-1]['states_published']) -
                            int(steady[0]['states_published'])) / \
            max(steady[-1]['stamp_s'] - steady[0]['stamp_s'], 1e-9)
    if driver:
        states = int(driver[-1]['states_published'])
        commands = int(driver[-1]['commands_received'])
        row.update(answered_pct=100.0 * commands / max(states, 1))
    if '--record' in extra:
        bag = Path(extra[extra.index('--record') + 1])
        counts = bag_counts(bag)
        row['bag_joint_states'] = counts.get('/exo/joint_states', 0)
        row['bag_commands'] = counts.get('/exo/command', 0)
        log_text = (LOGS / f'logs_{label}' / 'compose.log')
        row['published'] = published_counts(log_text)
    return row


def published_counts(log: Path) -> dict:
    """The loop process's own counts at exit ('compose: published ...' line)."""
    if not log.exists():
        return {}
    for line in reversed(log.read_text().splitlines()):
        if line.startswith('compose: published '):
            return json.loads(line.split(' ', 2)[2])
    return {}


def lockstep_speed(tmp: Path, duration: float, record: bool) -> dict:
    label = f'lockstep_{"rec" if record else "norec"}'
    argv = [sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup', '--lockstep', '--rate',
            '0', '--duration', str(duration), '--log-dir', str(tmp / label)]
    if record:
        argv += ['--record', str(tmp / f'{label}_bag')]
    t0 = time.monotonic()
    subprocess.run(argv, check=True, capture_output=True, text=True)
    timeline = json.loads((tmp / label / 'timeline.json').read_text())
    return {'label': label, 'sim_s': timeline['end_s'] - 1.0, 'loop_wall_s': timeline['wall_s'],
            'speed': (timeline['end_s'] - 1.0) / timeline['wall_s'],
            'cpu_ms_per_cycle': 1e3 * timeline['loop_cpu_s'] / max(timeline['cycles'], 1),
            'total_wall_s': time.monotonic() - t0}


def fmt(row: dict, key: str, spec: str = '.2f') -> str:
    value = row.get(key)
    return '-' if value is None else format(value, spec)


def table(record: dict) -> str:
    """The docs' tables of a result (bench/results/bench_loop.json)."""
    lines = []

    def out(text=''):
        lines.extend(text.split('\n'))
    rows, speeds = record['rows'], record['lockstep']
    out(f"1 kHz graph, {record['config']}, {record['duration_s']:g} s steady, mock in its "
        f"own process ({benchlib.provenance(record)})\n")
    out('(loop rows: the executor of the loop process and the loop thread\'s scheduling; '
          'default = events, SCHED_FIFO 50)\n')
    out('| topology | rate Hz | states Hz | busy p50 / p99 ms | loop CPU p50 ms | '
          'state age p50 / p99 ms | on time % | overruns | max gap ms | answered % | '
          'CPU % per process |')
    out('|---|---|---|---|---|---|---|---|---|---|---|')
    for r in rows:
        cpu = ', '.join(f'{k} {v:.0f}' for k, v in sorted(r['cpu_pct'].items()))
        age = (f"{fmt(r, 'age_p50_ms')} / {fmt(r, 'age_p99_ms')}" if 'age_p50_ms' in r else
               f"latency {fmt(r, 'latency_p50_ms')} / {fmt(r, 'latency_p99_ms')}")
        out(f"| {r['label']} | {fmt(r, 'rate_hz', '.0f')} | {fmt(r, 'states_hz', '.0f')} | "
              f"{fmt(r, 'busy_p50_ms')} / "
              f"{fmt(r, 'busy_p99_ms')} | {fmt(r, 'cpu_p50_ms')} | {age} | "
              f"{fmt(r, 'on_time_pct', '.2f')} | "
              f"{fmt(r, 'overruns', 'd')} | {fmt(r, 'max_gap_ms', '.1f')} | "
              f"{fmt(r, 'answered_pct', '.2f')} | {cpu} |")
    out('\n| recording | joint states published / in bag | commands published / in bag |')
    out('|---|---|---|')
    for r in rows:
        if 'bag_joint_states' in r:
            pub = r.get('published', {})
            out(f"| {r['label']} | {pub.get('/exo/joint_states', '?')} / "
                  f"{r['bag_joint_states']} | {pub.get('/exo/command', '?')} / "
                  f"{r['bag_commands']} |")
    out('\n| lockstep (--rate 0) | simulated s | loop wall s | simulated s per wall s | '
          'loop CPU ms per cycle |')
    out('|---|---|---|---|---|')
    for s in speeds:
        out(f"| {s['label']} | {s['sim_s']:.1f} | {s['loop_wall_s']:.2f} | {s['speed']:.2f} | "
              f"{s['cpu_ms_per_cycle']:.3f} |")
    for r in rows:
        for process, spent in sorted(r.get('profile', {}).items()):
            if 'error' in spent:
                out(f"\n{process} ({r['label']}): not profiled ({spent['error']})")
                continue
            threads = ', '.join(f'{name} {pct:.0f} %' for name, pct in
                                sorted(spent['threads'].items(), key=lambda kv: -kv[1]))
            out(f"\n| where {process} spends its time ({r['label']}, py-spy, "
                f"{spent['samples']} samples holding the GIL: {threads}) | self % |")
            out('|---|---|')
            for name, pct in spent['top']:
                out(f'| {name} | {pct:.1f} |')
    clients = [r for r in rows if 'client_hz' in r or r['label'].startswith('loop events, '
                                                                         'SCHED_FIFO 50')]
    if clients:
        out('\n| outside clients (each on every /exo topic, SCHED_FIFO 30) | clients | rate Hz | '
            'overruns | /exo/joint_states, /exo/command Hz at the slowest client |')
        out('|---|---|---|---|---|')
        for r in clients:
            hz = r.get('client_hz') or {}
            got = ', '.join(f"{hz.get(t, 0.0):.0f}" for t in ('/exo/joint_states',
                                                               '/exo/command')) if hz else '-'
            out(f"| {r['label']} | {r.get('clients', 0)} | {fmt(r, 'rate_hz', '.0f')} | "
                f"{fmt(r, 'overruns', 'd')} | {got} |")
    return '\n'.join(lines).strip('\n')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=20.0)
    parser.add_argument('--config', default='config/bringup.yaml')
    parser.add_argument('--out', default='', help='also write the rows here (JSON)')
    parser.add_argument('--quick', action='store_true', help='loop rows only')
    parser.add_argument('--only', default='', help='rows whose label contains this')
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        normal = ['--set', 'rt_loop.thread_priority=0']
        off = ['--set', 'rt_loop.broadcast=false']
        variants = [('loop single, normal', ['--executor', 'single', *normal], 0),
                    ('loop events, normal', normal, 0),
                    ('loop events, SCHED_FIFO 50 (default)', [], 0),
                    ('loop single, SCHED_FIFO 50', ['--executor', 'single'], 0),
                    ('default, 1 outside client', [], 1),
                    ('default, 3 outside clients', [], 3),
                    ('default, broadcast off (no broadcaster)', off, 0),
                    ('default, broadcast off, 3 outside clients', off, 3),
                    ('default, record inprocess (default)', ['--record', str(tmp / 'bag_in')],
                     0),
                    ('default, record inprocess, teleop (the fault campaign\'s)',
                     ['--record', str(tmp / 'bag_tel'), '--teleop'], 0),
                    ('default, record inprocess, normal', ['--record', str(tmp / 'bag_nn'),
                                                           *normal], 0),
                    ('default, record dds', ['--record', str(tmp / 'bag_dds'),
                                             '--recorder', 'dds'], 0)]
        if not args.quick:
            variants += [('separate events', ['--topology', 'separate', '--executor',
                                              'events'], 0)]
        for label, extra, clients in variants:
            if args.only not in label:
                continue
            rows.append(session(tmp, label.replace(' ', '_').replace(',', ''), extra,
                                args.duration, args.config, clients,
                                PROFILE_S if label == PROFILED else 0.0))
            rows[-1]['label'] = label
        speeds = [] if args.only else [lockstep_speed(tmp, 10.0, record)
                                       for record in (False, True)]
    if args.only and (benchlib.RESULTS / 'bench_loop.json').exists():
        # the rows run now replace those of the same label; the others are kept
        kept = benchlib.read('bench_loop')
        mine = {r['label'] for r in rows}
        rows = [r for r in kept['rows'] if r['label'] not in mine] + rows
        order = [label for label, _, _ in variants]
        rows.sort(key=lambda r: order.index(r['label']) if r['label'] in order else len(order))
        speeds = kept['lockstep']
    record_path = benchlib.write('bench_loop', {'config': args.config,
                                                'duration_s': args.duration, 'rows': rows,
                                                'lockstep': speeds})
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps({'rows': rows, 'lockstep': speeds}, indent=2))
    print('\n' + table(benchlib.read('bench_loop')))
    benchlib.update_docs('bench_loop', table)
    print(f'\n{record_path}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
