"""The full node graph at 1 kHz (config/bringup.yaml, mock hardware), composed and as
separate processes: loop latency, rate, cycles without a fresh command, CPU per process.

Latency = command arrival at motor_driver - the stamp of the joint state it answers (the
driver logs every one: motor_driver.latency_log). Rate = driver loop and state rate from
its diagnostics. Loss = joint states published - commands received. Asserts nothing.

Run: `python bench/bench_loop.py [--duration 30]` with env.sh sourced (or `make bench`).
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

TICKS = os.sysconf('SC_CLK_TCK')
FLOOR_HZ = 921  # plain-Python 1 kHz loop on this VM (research/rclpy-baseline.md section 4)


def cpu_s(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def children(pid: int) -> dict[int, str]:
    """Direct children of pid: {pid: node label} (from their command lines)."""
    out = {}
    for task in Path(f'/proc/{pid}/task').iterdir():
        for child in (task / 'children').read_text().split():
            cmd = Path(f'/proc/{child}/cmdline').read_bytes().split(b'\0')
            label = next((c.decode().rsplit('.', 1)[1] for c in cmd
                          if c.startswith(b'exo_teleop.nodes.')), '?')
            out[int(child)] = label
    return out


def last_loop_diagnostics(stop: threading.Event, found: dict) -> None:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_loop_probe', context=context)

    def on_diag(msg):
        for status in msg.status:
            if status.name == 'motor_driver: loop':
                found.update({kv.key: kv.value for kv in status.values})
                found.setdefault('rates', []).append(float(found['loop_rate_hz']))
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.shutdown(context=context)


def run(compose: bool, executor: str, duration: float, tmp: Path, config: str) -> dict:
    log = tmp / f'latency_{int(compose)}_{executor}.npy'
    argv = [sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup', '--config', config,
            '--executor', executor,
            '--duration', str(duration + 4.0), '--log-dir', str(tmp / f'logs_{int(compose)}'),
            '--set', f'motor_driver.latency_log={log}']
    if compose:
        argv.append('--compose')
    found, stop = {}, threading.Event()
    probe = threading.Thread(target=last_loop_diagnostics, args=(stop, found), daemon=True)
    probe.start()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    for line in proc.stdout:
        if 'motors enabled' in line:
            break
    time.sleep(2.0)  # warm-up
    pids = children(proc.pid)
    cpu0 = {p: cpu_s(p) for p in pids}
    t0 = time.monotonic()
    time.sleep(duration)
    cpu = {pids[p]: 100.0 * (cpu_s(p) - cpu0[p]) / (time.monotonic() - t0) for p in pids}
    counts_mid = dict(found)
    proc.wait(timeout=duration + 60)
    stop.set()
    probe.join(timeout=5)
    latency_ms = np.load(log) * 1e3 if log.exists() else np.array([np.nan])
    rates = found.get('rates', [np.nan])[4:-2] or [np.nan]
    states = int(counts_mid.get('states_published', 0))
    commands = int(counts_mid.get('commands_received', 0))
    return {'topology': 'composed' if compose else 'separate', 'executor': executor,
            'loop_hz': float(np.median(rates)),
            'latency_p50_ms': float(np.percentile(latency_ms, 50)),
            'latency_p99_ms': float(np.percentile(latency_ms, 99)),
            'latency_max_ms': float(np.max(latency_ms)),
            'states': states, 'commands': commands,
            'lost_pct': 100.0 * (states - commands) / max(states, 1),
            'no_new_command_cycles': int(counts_mid.get('cycles_no_new_command', 0)),
            'cpu_pct': cpu}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=30.0)
    parser.add_argument('--config', default='config/bringup.yaml',
                        help='bringup config (default: the 1 kHz one; config/demo.yaml: 250 Hz)')
    parser.add_argument('--out', default='out/bench_loop.json')
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for compose, executor in ((True, 'events'), (False, 'events'), (False, 'single')):
            rows.append(run(compose, executor, args.duration, Path(tmp), args.config))
    print(f'\nfull graph, {args.config}, {args.duration:g} s (plain-Python 1 kHz floor: '
          f'{FLOOR_HZ} Hz)\n')
    print('| topology | executor | loop Hz | latency p50 / p99 / max ms | states | commands '
          '| lost % | cycles w/o new command | CPU % per process |')
    print('|---|---|---|---|---|---|---|---|---|')
    for r in rows:
        cpu = ', '.join(f'{k} {v:.0f}' for k, v in sorted(r['cpu_pct'].items()))
        print(f"| {r['topology']} | {r['executor']} | {r['loop_hz']:.0f} | "
              f"{r['latency_p50_ms']:.2f} / {r['latency_p99_ms']:.2f} / "
              f"{r['latency_max_ms']:.1f} | {r['states']} | {r['commands']} | "
              f"{r['lost_pct']:.2f} | {r['no_new_command_cycles']} | {cpu} |")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
