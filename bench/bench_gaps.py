"""Worst gap of every real-time thread, per executor, under load (the faults issue: "no
real-time thread may depend on an executor that can hold the GIL").

Each row is one `exo-teleop bringup` of the default session (mock hardware, 1 kHz), with a
busy process on each core beside it, run for --duration seconds, the executor of every node
set to one kind. The threads, read from /diagnostics (each thread measures itself: the
longest time between two of its own cycles in each diagnostics window, wall clock; the
first WARM_UP_S of the run are left out):
- the real-time loop (loop topology: rt_loop `window_max_gap_ms`),
- motor_driver's own loop thread (separate topology: `thread_window_max_gap_ms`),
- the mock's plant thread (`plant_window_max_gap_ms`),
- the mock's CAN server threads, seen as the worst reply latency the driver measured
  (`reply_latency_max_ms`: frame sent -> reply read).
Asserts nothing. Run: `python bench/bench_gaps.py [--duration 600] [--only loop-events]`
with env.sh sourced. Writes bench/results/bench_gaps.json and the table in docs/faults.md.
"""

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchlib  # noqa: E402

GAP_LIMIT_MS = 20.0  # a 1 s window whose worst gap is above this is counted
WARM_UP_S = 10.0  # diagnostics of the first seconds after the first one are ignored
ROWS = {  # name: (topology, executor)
    'loop-events': ('loop', 'events'),
    'loop-single': ('loop', 'single'),
    'separate-events': ('separate', 'events'),
    'separate-single': ('separate', 'single'),
}


class Worst:
    """The largest value of each diagnostics key of interest, over the run."""

    KEYS = {'rt_loop: loop': ('window_max_gap_ms', 'rate_hz'),
            'motor_driver: loop': ('thread_window_max_gap_ms', 'reply_latency_max_ms',
                                   'loop_rate_hz'),
            'mock_hardware: plant': ('plant_window_max_gap_ms',)}

    def __init__(self, warm_up_s: float):
        self.values, self.rates, self.lock = {}, {}, threading.Lock()
        self.warm_up_s, self.first = warm_up_s, None
        self.windows = {}  # gap key -> every window's value (how often, not only how bad)

    def on_diagnostics(self, msg) -> None:
        now = time.monotonic()
        self.first = self.first or now
        if now - self.first < self.warm_up_s:  # start-up (imports, discovery) is not the run
            return
        for status in msg.status:
            keys = self.KEYS.get(status.name)
            if keys is None:
                continue
            kv = {v.key: v.value for v in status.values}
            with self.lock:
                for key in keys:
                    try:
                        value = float(kv[key])
                    except (KeyError, ValueError):
                        continue
                    if key.endswith('rate_hz'):
                        self.rates.setdefault(key, []).append(value)
                        continue
                    if key.endswith('gap_ms') and value == value:
                        self.windows.setdefault(key, []).append(value)
                    elif value == value:  # not NaN
                        self.values[key] = max(self.values.get(key, 0.0), value)


def run_row(name: str, duration_s: float, hogs: int) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    topology, executor = ROWS[name]
    argv = [sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup', '--duration',
            str(duration_s), '--topology', topology, '--set',
            f'mock_hardware.executor={executor}',
            # the emulated devices as hardware (not preempted by the hogs), as mock_hardware.yaml
            '--set', 'mock_hardware.thread_priority=60']
    argv += ['--executor', executor]
    worst = Worst(WARM_UP_S)
    node = rclpy.create_node(f'bench_gaps_{name.replace("-", "_")}')
    node.create_subscription(DiagnosticArray, '/diagnostics', worst.on_diagnostics, 100)
    from exo_teleop.nodes.common import die_with_parent
    busy = [subprocess.Popen([sys.executable, '-c', 'while True: pass'],  # noqa: PLW1509
                             preexec_fn=die_with_parent(os.getpid())) for _ in range(hogs)]
    bringup = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []  # read as it comes: a full pipe would block the bringup
    reader = threading.Thread(target=lambda: lines.extend(bringup.stdout), daemon=True)
    reader.start()
    try:
        while bringup.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.1)
        reader.join(timeout=5.0)
        out = ''.join(lines)
    finally:
        for p in busy:
            p.kill()
            p.wait()
        if bringup.poll() is None:
            bringup.kill()
        node.destroy_node()
    rates = {k: sorted(v)[len(v) // 2] for k, v in worst.rates.items() if v}
    worst.values.update({k: max(v) for k, v in worst.windows.items() if v})
    over = {f'windows_over_{GAP_LIMIT_MS:g}ms_{k}': sum(x > GAP_LIMIT_MS for x in v)
            for k, v in worst.windows.items()}
    over.update({f'windows_{k}': len(v) for k, v in worst.windows.items()})
    return {'row': name, 'topology': topology, 'executor': executor, 'duration_s': duration_s,
            'hogs': hogs, 'exit_code': bringup.returncode, **worst.values,
            **{f'median_{k}': v for k, v in rates.items()}, **over,
            'errors_reported': sum('ERROR' in line for line in lines),
            'bringup_tail': out.splitlines()[-3:]}


def fmt(row: dict, key: str) -> str:
    value = row.get(key)
    return '-' if value is None or value == 0.0 else f'{value:.1f}'


def table(record: dict) -> str:
    """The docs' table of a result (bench/results/bench_gaps.json)."""
    lines = [f"{record['duration_s']:g} s per row, {record['hogs']} busy processes beside the "
             f"session ({benchlib.provenance(record)}):", '',
             '| row | exit | rt loop gap ms | driver thread gap ms | plant thread gap ms | '
             'reply latency max ms | loop Hz (median) |', '|---|---|---|---|---|---|---|']
    for r in record['rows']:
        rate = r.get('median_rate_hz') or r.get('median_loop_rate_hz')
        lines.append(f'| {r["row"]} | {r["exit_code"]} | {fmt(r, "window_max_gap_ms")} | '
                     f'{fmt(r, "thread_window_max_gap_ms")} | '
                     f'{fmt(r, "plant_window_max_gap_ms")} | '
                     f'{fmt(r, "reply_latency_max_ms")} | '
                     f'{"-" if rate is None else f"{rate:.0f}"} |')
    return '\n'.join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=600.0)
    parser.add_argument('--hogs', type=int, default=os.cpu_count() or 2)
    parser.add_argument('--only', default='', help='comma-separated rows: ' + ', '.join(ROWS))
    args = parser.parse_args()
    import rclpy
    rclpy.init()
    names = [n for n in args.only.split(',') if n] or list(ROWS)
    results = []
    for name in names:
        results.append(run_row(name, args.duration, args.hogs))
        sys.stderr.write(json.dumps(results[-1]) + '\n')
    rclpy.shutdown()
    benchlib.write('bench_gaps', {'duration_s': args.duration, 'hogs': args.hogs,
                                  'rows': results})
    print(table(benchlib.read('bench_gaps')))
    benchlib.update_docs('bench_gaps', table)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
