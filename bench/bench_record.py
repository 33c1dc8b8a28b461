"""Recording cost: 8 topics (4 JointState + 4 WrenchStamped) at 1 kHz from a separate process,
recorded by `exo-teleop record` (zstd, then no compression) and, for comparison, received by
a plain subscriber that deserializes every message. Writes bench/results/bench_record.json
and the table in docs/recording.md; asserts nothing.

Run: `python bench/bench_record.py [--duration 30]` with env.sh sourced (or `make bench`).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchlib  # noqa: E402

TICKS = os.sysconf('SC_CLK_TCK')
TOPICS = [f'/exo/bench/joint_{i}' for i in range(4)] + [f'/exo/bench/wrench_{i}'
                                                        for i in range(4)]


def cpu_s(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def publisher(duration: float) -> None:
    """Publish every topic each 1 ms tick for `duration` s; print the counts as JSON."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    qos = QoSProfile(depth=1000)
    pubs = [node.create_publisher(JointState if 'joint' in t else WrenchStamped, t, qos)
            for t in TOPICS]
    js = JointState(name=['shoulder_1', 'shoulder_2', 'shoulder_3', 'elbow'],
                    position=[0.1] * 4, velocity=[0.2] * 4, effort=[0.3] * 4)
    wr = WrenchStamped()
    time.sleep(3.0)  # discovery by the recorder
    sent = 0
    end = time.monotonic() + duration
    deadline = time.monotonic()
    while time.monotonic() < end:
        stamp = node.get_clock().now().to_msg()
        for pub in pubs:
            msg = js if pub.msg_type is JointState else wr
            msg.header.stamp = stamp
            pub.publish(msg)
            sent += 1
        deadline += 0.001
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    time.sleep(1.0)
    print(json.dumps({'sent': sent}))
    node.destroy_node()
    rclpy.shutdown()


def plain(duration: float) -> None:
    """Subscribe to every topic, deserializing; print the count as JSON."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('bench_plain')
    count = [0]

    def on(msg):
        count[0] += 1
    for t in TOPICS:
        node.create_subscription(JointState if 'joint' in t else WrenchStamped, t, on,
                                 QoSProfile(depth=1000))
    end = time.monotonic() + duration
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({'received': count[0]}))
    node.destroy_node()
    rclpy.shutdown()


def run_case(label: str, duration: float, consumer: list[str], bag: Path | None) -> dict:
    me = [sys.executable, __file__]
    pub = subprocess.Popen([*me, '--role', 'publisher', '--duration', str(duration)],
                           stdout=subprocess.PIPE, text=True)
    cons = subprocess.Popen(consumer, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True)
    time.sleep(2.5)
    c0 = cpu_s(cons.pid)
    t0 = time.monotonic()
    time.sleep(duration)
    cpu = (cpu_s(cons.pid) - c0) / (time.monotonic() - t0)
    sent = json.loads(pub.communicate(timeout=60)[0].strip().splitlines()[-1])['sent']
    out = cons.communicate(timeout=60)[0].strip().splitlines()
    row = {'consumer': label, 'sent': sent, 'cpu_pct': 100 * cpu, 'bag_kb_s': None}
    if bag is not None:
        from exo_teleop.bag.reader import read_messages
        row['received'] = len([m for m in read_messages(bag) if m.topic in TOPICS])
        row['bag_kb_s'] = sum(f.stat().st_size for f in bag.glob('*.mcap')) / duration / 1e3
    else:
        row['received'] = json.loads(out[-1])['received']
    return row


def table(record: dict) -> str:
    """The docs' table of a result (bench/results/bench_record.json)."""
    lines = [f"8 topics x 1 kHz, {record['duration_s']:g} s; sent = published by the "
             f"publisher process ({benchlib.provenance(record)}):", '',
             '| consumer | sent | received / recorded | lost | consumer CPU | bag bytes/s |',
             '|---|---|---|---|---|---|']
    for r in record['rows']:
        lost = r['sent'] - r['received']
        rate = '-' if r['bag_kb_s'] is None else f"{r['bag_kb_s']:.0f} kB/s"
        lines.append(f"| {r['consumer']} | {r['sent']} | {r['received']} | {lost} "
                     f"({100 * lost / r['sent']:.2f} %) | {r['cpu_pct']:.0f} % | {rate} |")
    return '\n'.join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--duration', type=float, default=30.0)
    parser.add_argument('--role', choices=('publisher', 'plain'))
    args = parser.parse_args()
    if args.role == 'publisher':
        return publisher(args.duration)
    if args.role == 'plain':
        return plain(args.duration + 4.0)
    exo = [sys.executable, '-m', 'exo_teleop.tools.cli']
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for compression in ('zstd', 'none'):
            bag = Path(tmp) / f'bag_{compression}'
            rows.append(run_case(
                f'recorder, {compression}', args.duration,
                [*exo, 'record', '-o', str(bag), '--compression', compression, '--duration',
                 str(args.duration + 4.0), '--topics', *TOPICS], bag))
        rows.append(run_case('plain deserializing subscriber', args.duration,
                             [sys.executable, __file__, '--role', 'plain', '--duration',
                              str(args.duration)], None))
    benchlib.write('bench_record', {'duration_s': args.duration, 'rows': rows})
    print(table(benchlib.read('bench_record')))
    benchlib.update_docs('bench_record', table)


if __name__ == '__main__':
    main()
