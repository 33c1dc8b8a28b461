"""Reading a session bag: the bag reader and `load_series` (what `report` and `experiment`
run on every bag) against rclpy's deserialize_message per message, on a synthetic bag of a
1 kHz session (4 JointState and 2 WrenchStamped topics at 1 kHz, written by BagWriter).
Writes bench/results/bench_read.json and the table in docs/recording.md; asserts nothing
(the arrays' equality is test/bag/test_cdr.py's and the
series' shape test/tools/test_record_play_report.py's).

Run: `python bench/bench_read.py [--seconds 5]` with env.sh sourced (or `make bench`).
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

from geometry_msgs.msg import WrenchStamped
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from exo_teleop.bag import cdr
from exo_teleop.bag.reader import bag_files, read_messages
from exo_teleop.bag.writer import BagWriter
from exo_teleop.core.tables import JOINT_NAMES
from exo_teleop.tools.report_cmd import load_series

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchlib  # noqa: E402

JOINT_TOPICS = ['/exo/joint_states', '/exo/command', '/exo/reference', '/exo/external_torque']
WRENCH_TOPICS = ['/exo/ft/elbow', '/exo/ft/hand']


def write_bag(directory: Path, seconds: float) -> int:
    """A bag of `seconds` at 1 kHz on every topic; returns the message count."""
    js = JointState(name=list(JOINT_NAMES), position=[0.1] * 4, velocity=[0.2] * 4,
                    effort=[0.3] * 4)
    wr = WrenchStamped()
    wr.header.frame_id = 'hand_ft'
    n = 0
    with BagWriter(directory, 'zstd') as bag:
        for topic in JOINT_TOPICS:
            bag.add_topic(topic, 'sensor_msgs/msg/JointState')
        for topic in WRENCH_TOPICS:
            bag.add_topic(topic, 'geometry_msgs/msg/WrenchStamped')
        for k in range(int(seconds * 1000)):
            t_ns = 1_800_000_000_000_000_000 + k * 1_000_000
            js.header.stamp.sec, js.header.stamp.nanosec = divmod(t_ns, 10**9)
            wr.header.stamp = js.header.stamp
            js.position = [0.001 * k] * 4
            wr.wrench.force.x = 0.01 * k
            for topic in JOINT_TOPICS:
                bag.write(topic, cdr.serialize(js, serialize_message), t_ns, t_ns)
                n += 1
            for topic in WRENCH_TOPICS:
                bag.write(topic, cdr.serialize(wr, serialize_message), t_ns, t_ns)
                n += 1
    return n


def timed(fn, repeat: int = 5) -> float:
    best = float('inf')
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def merged_read(directory: Path) -> None:
    """The reader as it was: the mcap reader's own log-time merge."""
    for file in bag_files(directory):
        with open(file, 'rb') as f:
            for _ in make_reader(f).iter_messages(log_time_order=True):
                pass


def rclpy_series(messages) -> None:
    """Every hot message through rclpy's deserialize_message (as load_series once did)."""
    classes = {'sensor_msgs/msg/JointState': JointState,
               'geometry_msgs/msg/WrenchStamped': WrenchStamped}
    for m in messages:
        deserialize_message(m.data, classes[m.type])


def cdr_series(messages) -> None:
    for m in messages:
        if m.type == 'sensor_msgs/msg/JointState':
            cdr.read_joint_state(m.data)
        else:
            cdr.read_wrench_stamped(m.data)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=5.0, help='session length [s]')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp) / 'bag'
        n = write_bag(directory, args.seconds)
        messages = read_messages(directory)
        rows = [('read: iterate in the mcap reader\'s log-time order (no objects made)',
                 timed(lambda: merged_read(directory))),
                ('read: read_messages (file order, one stable sort, named tuples)',
                 timed(lambda: read_messages(directory))),
                ('decode: rclpy deserialize_message', timed(lambda: rclpy_series(messages))),
                ('decode: bag/cdr.py readers', timed(lambda: cdr_series(messages))),
                ('load_series (read + decode + arrays)', timed(lambda: load_series(directory)))]
    benchlib.write('bench_read', {'seconds': args.seconds, 'messages': n,
                                  'rows': [{'step': label, 's': s} for label, s in rows]})
    print(table(benchlib.read('bench_read')))
    benchlib.update_docs('bench_read', table)


def table(record: dict) -> str:
    """The docs' table of a result (bench/results/bench_read.json)."""
    n = record['messages']
    lines = [f"{n} messages ({record['seconds']:g} s of 6 topics at 1 kHz), best of 5 "
             f"({benchlib.provenance(record)}):", '', '| step | s | us per message |',
             '|---|---|---|']
    lines += [f"| {r['step']} | {r['s']:.3f} | {1e6 * r['s'] / n:.1f} |" for r in record['rows']]
    return '\n'.join(lines)


if __name__ == '__main__':
    main()
