"""Devices at 1 kHz: motor_driver + mock_hardware + ft_sensor, composed in one process
(virtual CAN) and as three processes (socketcand on 127.0.0.1). Writes
bench/results/bench_devices.json and the table in docs/devices.md; asserts nothing.

Run: `python bench/bench_devices.py [--duration 30]` (with env.sh sourced, or `make bench`).
"""

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from exo_teleop.nodes.common import GIL_SWITCH_INTERVAL_S

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchlib  # noqa: E402

BIN = Path(sys.executable).parent
TICKS = os.sysconf('SC_CLK_TCK')


def cpu_s(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def number(text: str):
    """A diagnostics value as a float when it is one (some are words: the scheduling)."""
    try:
        return float(text)
    except ValueError:
        return text


class Probe:
    """Counts joint states and wrenches, keeps the driver's loop diagnostics."""

    def __init__(self, node):
        self.states = self.wrenches = 0
        self.loop = []
        node.create_subscription(JointState, '/exo/joint_states', self._state, 100)
        node.create_subscription(WrenchStamped, '/exo/ft/hand', self._wrench, 100)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._diag, 100)

    def _state(self, msg):
        self.states += 1

    def _wrench(self, msg):
        self.wrenches += 1

    def _diag(self, msg):
        for status in msg.status:
            if status.name == 'motor_driver: loop':
                self.loop.append({kv.key: number(kv.value) for kv in status.values})


def summarize(label, probe, seconds, cpu):
    loop = probe.loop[2:] or probe.loop  # skip start-up windows
    p50 = sorted(x['reply_latency_p50_ms'] for x in loop)[len(loop) // 2] if loop else float('nan')
    p99 = max(x['reply_latency_p99_ms'] for x in loop) if loop else float('nan')
    rate = sum(x['loop_rate_hz'] for x in loop) / len(loop) if loop else float('nan')
    lost = int(loop[-1]['frames_lost'] - probe.loop[0]['frames_lost']) if loop else -1
    print(json.dumps({'topology': label, 'loop_hz': rate, 'joint_states_hz':
                      probe.states / seconds, 'hand_wrench_hz': probe.wrenches / seconds,
                      'reply_p50_ms': p50, 'reply_p99_ms': p99, 'frames_lost': lost,
                      'cpu_pct': {k: 100 * v / seconds for k, v in cpu.items()}}))


def table(record: dict) -> str:
    """The docs' table of a result (bench/results/bench_devices.json)."""
    lines = [f"{record['duration_s']:g} s per topology ({benchlib.provenance(record)}):", '',
             '| topology | driver loop Hz | joint_states /s | hand wrench /s | reply p50 ms '
             '| reply p99 ms | frames lost | CPU (% of one core) |',
             '|---|---|---|---|---|---|---|---|']
    for r in record['rows']:
        cpu = ', '.join(f'{k} {v:.0f} %' for k, v in r['cpu_pct'].items())
        lines.append(f"| {r['topology']} | {r['loop_hz']:.0f} | {r['joint_states_hz']:.0f} | "
                     f"{r['hand_wrench_hz']:.0f} | {r['reply_p50_ms']:.3f} | "
                     f"{r['reply_p99_ms']:.3f} | {r['frames_lost']} | {cpu} |")
    return '\n'.join(lines)


def composed(seconds: float) -> None:
    from exo_teleop.nodes.ft_sensor import FtSensor
    from exo_teleop.nodes.mock_hardware import MockHardware
    from exo_teleop.nodes.motor_driver import MotorDriver
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    rclpy.init()
    mock = MockHardware(parameter_overrides=[
        Parameter('can_interface', value='virtual'), Parameter('can_channel', value='bench'),
        Parameter('elbow.port', value=0), Parameter('hand.port', value=0)])
    driver = MotorDriver(parameter_overrides=[Parameter('can_interface', value='virtual'),
                                              Parameter('can_channel', value='bench'),
                                              Parameter('silent_timeout_s', value=10.0)])
    ft = FtSensor(parameter_overrides=[
        Parameter('elbow.port', value=mock.sensors['elbow'].port),
        Parameter('hand.port', value=mock.sensors['hand'].port)])
    node = rclpy.create_node('bench_probe')
    probe = Probe(node)
    executor = SingleThreadedExecutor()
    for n in (mock, driver, ft, node):
        executor.add_node(n)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    time.sleep(2.0)
    probe.states = probe.wrenches = 0
    c0 = cpu_s(os.getpid())
    time.sleep(seconds)
    summarize('one process (virtual CAN)', probe, seconds,
              {'all': cpu_s(os.getpid()) - c0})
    executor.shutdown(timeout_sec=2.0)
    thread.join(timeout=2.0)
    for n in (mock, driver, ft):
        n.close()
    rclpy.shutdown()


def separate(seconds: float) -> None:
    can_port, elbow, hand = benchlib.free_port(), benchlib.free_port(socket.SOCK_DGRAM), \
        benchlib.free_port(socket.SOCK_DGRAM)
    procs = {'mock': [BIN / 'mock_hardware', '--ros-args', '-p', 'can_interface:=socketcand',
                      '-p', f'socketcand_port:={can_port}', '-p', f'elbow.port:={elbow}',
                      '-p', f'hand.port:={hand}']}
    env = dict(os.environ)
    running = {'mock': subprocess.Popen(procs['mock'], stdout=subprocess.DEVNULL,
                                        stderr=subprocess.DEVNULL, env=env)}
    time.sleep(1.5)
    running['driver'] = subprocess.Popen(
        [BIN / 'motor_driver', '--ros-args', '-p', 'can_interface:=socketcand', '-p',
         f'socketcand_port:={can_port}', '-p', 'silent_timeout_s:=10.0'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    running['ft'] = subprocess.Popen(
        [BIN / 'ft_sensor', '--ros-args', '-p', f'elbow.port:={elbow}', '-p',
         f'hand.port:={hand}'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    rclpy.init()
    node = rclpy.create_node('bench_probe')
    probe = Probe(node)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    time.sleep(3.0)
    probe.states = probe.wrenches = 0
    c0 = {k: cpu_s(p.pid) for k, p in running.items()}
    time.sleep(seconds)
    cpu = {k: cpu_s(p.pid) - c0[k] for k, p in running.items()}
    summarize('three processes (socketcand)', probe, seconds, cpu)
    executor.shutdown(timeout_sec=2.0)
    thread.join(timeout=2.0)
    rclpy.shutdown()
    for p in running.values():
        p.send_signal(signal.SIGINT)
    for p in running.values():
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--duration', type=float, default=30.0)
    parser.add_argument('--only', choices=('composed', 'separate'))
    args = parser.parse_args()
    if args.only is None:  # each topology in a fresh interpreter; each prints its row (JSON)
        rows = []
        for only in ('composed', 'separate'):
            out = subprocess.run([sys.executable, __file__, '--duration', str(args.duration),
                                  '--only', only], check=True, capture_output=True, text=True)
            rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
        benchlib.write('bench_devices', {'duration_s': args.duration, 'rows': rows})
        print(table(benchlib.read('bench_devices')))
        benchlib.update_docs('bench_devices', table)
        return
    (composed if args.only == 'composed' else separate)(args.duration)


if __name__ == '__main__':
    main()
