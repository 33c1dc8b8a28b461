"""An outside client of a running session, as a plot tool or `ros2 topic echo` is one: it
subscribes to every /exo topic it finds (raw bytes, nothing decoded, best effort as a
viewer would), counts what arrives, and on SIGINT / SIGTERM prints one JSON line
{"topics": {topic: messages}, "spans_s": {topic: s}, "span_s": s, "start_unix_s": t0,
"end_unix_s": t1} over the time since it found its topics. It looks until no new /exo topic
has appeared for SETTLE_S (at most --find-s), then prints `counting` and counts; it keeps
looking once a second while it counts, and a topic found then is counted from then (its own
span: on a loaded host discovery can pause longer than SETTLE_S). `start(n)`,
`wait_counting(clients)` and `stop(clients)` run n of them.

    python bench/outside_client.py [--find-s 30]

Used by bench/bench_loop.py and test/nodes/test_outside_clients.py, at SCHED_FIFO 30 (below
the loop and the emulated devices), so that on a loaded 2-core host it does get the CPU it
needs to read (at normal priority it is starved there and hardly reads: that hides what it
costs the loop).
"""

import argparse
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

PRIORITY = 30  # SCHED_FIFO: below the loop (50) and the emulated devices (40)
QUEUE_DEPTH = 50  # per topic: 1 s at the outside rate (50 Hz)
SETTLE_S = 2.0  # no new topic for this long: start counting (and keep looking)
LOOK_EVERY_S = 1.0  # while counting, look for topics not found yet this often


def start(n: int, find_s: float = 30.0) -> list:
    """n clients, each its own process at SCHED_FIFO PRIORITY."""
    from exo_teleop.realtime import fifo_preexec
    return [subprocess.Popen([sys.executable, str(Path(__file__).resolve()), '--find-s',
                              str(find_s)], stdout=subprocess.PIPE, text=True,
                             preexec_fn=fifo_preexec(PRIORITY)) for _ in range(n)]


def wait_counting(clients: list) -> None:
    """Until every client has found its topics and counts (its `counting` line)."""
    for client in clients:
        line = client.stdout.readline()
        if line.strip() != 'counting':
            raise RuntimeError(f'outside client: {line!r} instead of counting')


def stop(clients: list, timeout_s: float = 60.0, dump_after_s: float = 10.0) -> list:
    """SIGINT each client; their results (the JSON line), each with 'hz': {topic: Hz}. A
    client still running dump_after_s after the signal gets its Python stacks taken (py-spy
    dump) into 'stuck', so that a client that does not stop says where it is; one still
    running after timeout_s is killed. A client that printed no line: {'stuck': its stacks,
    'hz': {}}."""
    for client in clients:
        client.send_signal(signal.SIGINT)
    sent_s = time.monotonic()
    out = []
    for client in clients:
        text, stuck = _wait(client, sent_s + dump_after_s, sent_s + timeout_s)
        lines = [line for line in text.splitlines() if line.startswith('{')]
        result = json.loads(lines[-1]) if lines else {'topics': None}
        spans = result.get('spans_s', {})
        result['hz'] = {t: n / max(spans.get(t, result['span_s']), 1e-9)
                        for t, n in (result['topics'] or {}).items()}
        if stuck is not None:
            result['stuck'] = stuck
        out.append(result)
    return out


def _wait(client, dump_at_s: float, kill_at_s: float) -> tuple[str, str | None]:
    """The client's output once it exits, and its stacks if it ran past dump_at_s (killed at
    kill_at_s)."""
    stuck = None
    for deadline_s in (dump_at_s, kill_at_s):
        try:
            exited = client.poll() is not None  # a pipe to drain, not a deadline
            text, _ = client.communicate(
                timeout=None if exited else max(0.0, deadline_s - time.monotonic()))
            return text or '', stuck
        except subprocess.TimeoutExpired:
            if stuck is None:
                stuck = _stacks(client.pid)
    client.kill()
    text, _ = client.communicate()
    return text or '', f'{stuck}\n(killed {kill_at_s - dump_at_s:.0f} s after the dump)'


def _stacks(pid: int) -> str:
    """py-spy dump of a running process (every thread's Python stack), or why not."""
    import shutil
    spy = shutil.which('py-spy') or str(Path(sys.executable).with_name('py-spy'))
    try:
        done = subprocess.run([spy, 'dump', '--pid', str(pid)], capture_output=True,
                              text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as err:
        return f'no stacks: {err!r}'
    return (done.stdout or done.stderr).strip()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--find-s', type=float, default=30.0,
                        help='look for /exo topics at most this long before counting')
    args = parser.parse_args()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions

    from exo_teleop.nodes.recorder import message_class
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('outside_client')
    executor = SingleThreadedExecutor()  # one, kept (rclpy.spin_once adds and removes the node)
    executor.add_node(node)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    counts, since = {}, {}  # topic -> messages, monotonic s it is counted from
    # best effort, as the sensor-data profile, but 1 s deep at the outside rate: what is
    # counted is what the session delivered, not what this client's own stall (three such
    # clients share two cores with the session) pushed out of a 5-deep queue
    qos = QoSProfile(depth=QUEUE_DEPTH, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.BEST_EFFORT)

    def look() -> bool:
        """Subscribe to every /exo topic not yet found; whether there was one."""
        new = False
        for topic, types in node.get_topic_names_and_types():
            if topic.startswith('/exo/') and topic not in counts:
                counts[topic], since[topic], new = 0, time.monotonic(), True
                node.create_subscription(message_class(types[0]), topic,
                                         lambda _, t=topic: counts.__setitem__(t, counts[t] + 1),
                                         qos, raw=True)
        return new

    end = time.monotonic() + args.find_s
    found_s = time.monotonic()
    while time.monotonic() < end and not stop and \
            not (counts and time.monotonic() - found_s > SETTLE_S):
        if look():
            found_s = time.monotonic()
        executor.spin_once(timeout_sec=0.1)
    start_s, start_unix_s = time.monotonic(), time.time()
    for topic in counts:  # from here on
        counts[topic], since[topic] = 0, start_s
    sys.stdout.write('counting\n')
    sys.stdout.flush()
    next_look = start_s + LOOK_EVERY_S
    while not stop:
        executor.spin_once(timeout_sec=0.1)
        if time.monotonic() >= next_look:
            look()
            next_look = time.monotonic() + LOOK_EVERY_S
    end_s = time.monotonic()
    span_s = end_s - start_s
    sys.stdout.write(json.dumps({'topics': counts, 'span_s': span_s,
                                 'spans_s': {t: end_s - since[t] for t in counts},
                                 'start_unix_s': start_unix_s,
                                 'end_unix_s': start_unix_s + span_s}) + '\n')
    sys.stdout.flush()
    executor.shutdown(timeout_sec=1.0)  # not forever: a stuck callback must not keep it
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
