"""The bare transports of the teleoperation link: two processes on loopback and nothing else.
One end sends a pose's CDR bytes and waits for the other to send them back; the round trip
is timed by the sender's monotonic clock. Transports:
- `dds`: rclpy publishers and raw subscriptions under the host-local profile (UDPv4 on
  127.0.0.1, the profile the DDS link's participant has on one host);
- `zenoh`: two link/zenoh_link.ZenohLink ends of a direct deployment (mutual TLS, the
  low-latency transport, a MAC on each sample checked on arrival);
- `zenoh-unsigned`: the same with require_signature false (no MAC).
Both ends run at SCHED_FIFO 30 (the link's `link_priority`); the sender waits on a blocking
call (the executor, an event), never by polling. bench_teleop.py runs this (`--transports`).

Child process: `python teleop_transports.py KIND ROLE ARG N` (ROLE echo | send; ARG the
domain or the deployment's directory); the sender prints its round trips [ms] as JSON.
"""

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

TRANSPORTS = ('dds', 'zenoh', 'zenoh-unsigned')
PRIORITY = 30  # the link process's (teleop_bridge's link_priority)
GAP_S = 0.002  # between round trips: the link's pose rate
PAYLOAD = b'\x00\x01\x00\x00' + bytes(64)  # CDR-sized: carried, never decoded
TIMEOUT_S = 0.2


def _dds(role: str, domain: str, n: int) -> list:
    from exo_teleop.nodes.dds_scope import apply_host_local
    os.environ['ROS_DOMAIN_ID'] = domain
    apply_host_local()
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data as qos
    from rclpy.serialization import serialize_message
    rclpy.init()
    node = rclpy.create_node(f'transport_{role}')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    if role == 'echo':
        pub = node.create_publisher(PoseStamped, '/bench/pong', qos)
        node.create_subscription(PoseStamped, '/bench/ping', pub.publish, qos, raw=True)
        while True:
            executor.spin_once(timeout_sec=1.0)
    got = []
    pub = node.create_publisher(PoseStamped, '/bench/ping', qos)
    node.create_subscription(PoseStamped, '/bench/pong',
                             lambda raw: got.append(time.monotonic_ns()), qos, raw=True)
    data = serialize_message(PoseStamped())
    while pub.get_subscription_count() == 0 or node.count_publishers('/bench/pong') == 0:
        executor.spin_once(timeout_sec=0.05)
    time.sleep(1.0)  # matched both ways

    def one() -> float | None:
        count, sent_ns = len(got), time.monotonic_ns()
        pub.publish(data)
        end = time.monotonic() + TIMEOUT_S
        while len(got) == count and time.monotonic() < end:
            executor.spin_once(timeout_sec=TIMEOUT_S)
        return (got[-1] - sent_ns) / 1e6 if len(got) > count else None
    return _paced(one, n)


def _paced(one, n: int) -> list:
    """n round trips, GAP_S apart (the link's pose rate)."""
    out = []
    for _ in range(n):
        out.append(one())
        time.sleep(GAP_S)
    return out


def _zenoh(role: str, directory: str, n: int, signed: bool) -> list:
    from exo_teleop.link.zconfig import load_link
    from exo_teleop.link.zenoh_link import ZenohLink
    side = 'follower' if role == 'echo' else 'leader'
    peer = 'leader' if side == 'follower' else 'follower'
    settings = load_link(Path(directory) / f'{side}.json5', side, side)
    arrived = threading.Event()
    got = []
    link = None

    def on_data(name, payload):
        if role == 'echo':
            link.send('/teleop/follower/wrench', payload)
        else:
            got.append(time.monotonic_ns())
            arrived.set()
    link = ZenohLink(settings, side, peer, signed, on_data, log=lambda line: None)
    link.start()
    if role == 'echo':
        while True:
            time.sleep(1.0)
    while link.status()['state'] != 'up':
        time.sleep(0.05)
    time.sleep(1.0)

    def one() -> float | None:
        arrived.clear()
        count, sent_ns = len(got), time.monotonic_ns()
        link.send('/teleop/leader/pose', PAYLOAD)
        arrived.wait(TIMEOUT_S)
        return (got[-1] - sent_ns) / 1e6 if len(got) > count else None
    try:
        return _paced(one, n)
    finally:
        link.close()


def _child(kind: str, role: str, arg: str, n: int) -> int:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(PRIORITY))
    if kind == 'dds':
        rtts = _dds(role, arg, n)
    else:
        rtts = _zenoh(role, arg, n, signed=kind == 'zenoh')
    sys.stdout.write(json.dumps(rtts) + '\n')
    return 0


def measure(kind: str, n: int) -> dict:
    """n round trips of one transport: {'rtt_ms': array, 'lost': count}."""
    script = [sys.executable, str(Path(__file__).resolve())]
    with tempfile.TemporaryDirectory(prefix='transport_') as tmp:
        if kind == 'dds':
            arg = os.environ.get('ROS_DOMAIN_ID', '0')
        else:
            from exo_teleop.link import deploy
            deploy.make_direct_deployment(Path(tmp), f'tls/127.0.0.1:{benchlib.free_port()}',
                                          ['127.0.0.1'])
            arg = tmp
        echo = subprocess.Popen([*script, kind, 'echo', arg, str(n)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            out = subprocess.run([*script, kind, 'send', arg, str(n)], capture_output=True,
                                 text=True, timeout=60 + n * 0.05)
        finally:
            echo.kill()
            echo.wait()
    if out.returncode != 0:
        raise RuntimeError(f'{kind} sender failed: {out.stderr.strip()[-500:]}')
    rtts = json.loads(out.stdout.strip().splitlines()[-1])
    kept = [r for r in rtts if r is not None]
    return {'rtt_ms': np.array(kept), 'lost': len(rtts) - len(kept)}


def pooled(kind: str, parts: list) -> dict:
    rtt_ms = np.concatenate([p['rtt_ms'] for p in parts])
    p50, p90, p99 = np.percentile(rtt_ms, [50, 90, 99])
    return {'transport': kind, 'round_trips': int(len(rtt_ms)),
            'lost': int(sum(p['lost'] for p in parts)), 'rtt_p50_ms': float(p50),
            'rtt_p90_ms': float(p90), 'rtt_p99_ms': float(p99),
            'rtt_max_ms': float(rtt_ms.max())}


def table(rows: list, per_round: int, rounds: int) -> str:
    lines = [f'The bare transports, two processes at SCHED_FIFO {PRIORITY} on loopback, '
             f'{per_round} round trips each in {rounds} rounds:', '',
             '| transport | round trips (lost) | round trip p50 / p90 / p99 / max ms |',
             '|---|---|---|']
    for r in rows:
        lines.append(f"| {r['transport']} | {r['round_trips']} ({r['lost']}) | "
                     f"{r['rtt_p50_ms']:.3f} / {r['rtt_p90_ms']:.3f} / {r['rtt_p99_ms']:.3f} "
                     f"/ {r['rtt_max_ms']:.2f} |")
    return '\n'.join(lines)


if __name__ == '__main__':
    raise SystemExit(_child(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])))
