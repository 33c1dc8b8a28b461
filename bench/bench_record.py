"""Recording cost: 8 topics (4 JointState + 4 WrenchStamped) at 1 kHz from a separate process,
recorded by `exo-teleop record` (zstd, then no compression) and, for comparison, received by
a plain subscriber that deserializes every message. Prints a table; asserts nothing.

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


def run_case(label: str, duration: float, consumer: list[str], bag: Path | None) -> str:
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
    if bag is not None:
        from exo_teleop.bag.reader import read_messages
        got = len([m for m in read_messages(bag) if m.topic in TOPICS])
        size = sum(f.stat().st_size for f in bag.glob('*.mcap'))
        rate = f'{size / duration / 1e3:.0f} kB/s'
    else:
        got = json.loads(out[-1])['received']
        rate = '-'
    return (f'| {label} | {sent} | {got} | {sent - got} ({100 * (sent - got) / sent:.2f} %) '
            f'| {100 * cpu:.0f} % | {rate} |')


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
    print(f'**8 topics x 1 kHz, {args.duration:g} s** (sent = published by the publisher '
          'process)\n')
    print('| consumer | sent | received / recorded | lost | consumer CPU | bag bytes/s |')
    print('|---|---|---|---|---|---|')
    print('\n'.join(rows))


if __name__ == '__main__':
    main()
