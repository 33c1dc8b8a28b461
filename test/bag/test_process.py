"""bag/process.py: the bag writer in a child process, fed over a pipe."""

import io
import os
import signal
import struct
import subprocess
import sys
import time

import pytest
import yaml
from mcap.reader import make_reader
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from exo_teleop.bag.process import BagProcess, serve
from exo_teleop.bag.reader import read_messages

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone

TOPIC = '/exo/joint_states'
TYPE = 'sensor_msgs/msg/JointState'


# rclpy leaves the padding of its CDR uninitialised: serialize each message once
DATA = [serialize_message(JointState(name=['a'], position=[float(k)])) for k in range(3000)]


def cdr(k: int) -> bytes:
    return DATA[k]


def frames(n: int) -> bytes:
    """A topic frame and n message frames, built by hand from the documented layout."""
    body = b'{"name": "%s", "type": "%s", "qos": null}' % (TOPIC.encode(), TYPE.encode())
    out = b'T' + struct.pack('<I', len(body)) + body
    for k in range(n):
        data = cdr(k)
        out += b'M' + struct.pack('<HIqq', 0, len(data), 10**9 + k * 10**6, 10**9) + data
    return out


def test_hand_built_frames_become_a_bag_and_a_cut_frame_is_dropped(tmp_path):
    stream = frames(50)
    summary = serve(io.BytesIO(stream[:-3]), {  # the last frame cut off, as by a death
        'directory': str(tmp_path / 'b'), 'compression': 'zstd', 'chunk_size_bytes': 4096,
        'max_file_bytes': 0, 'max_file_duration_s': 0.0})
    assert summary == {'messages': 49, 'truncated': True}
    messages = list(read_messages(tmp_path / 'b'))
    assert [m.data for m in messages] == [cdr(k) for k in range(49)]
    assert [m.log_time_ns for m in messages] == [10**9 + k * 10**6 for k in range(49)]


def test_close_sends_everything_and_waits_for_the_finished_bag(tmp_path):
    bag = BagProcess(tmp_path / 'b', chunk_size_bytes=4096)
    bag.add_topic(TOPIC, TYPE)
    for k in range(3000):
        bag.write(TOPIC, cdr(k), 10**9 + k * 10**6)
        if k % 100 == 0:
            bag.flush()
    assert bag.close() == {'messages': 3000, 'truncated': False}
    info = yaml.safe_load((tmp_path / 'b' / 'metadata.yaml').read_text())
    assert info['rosbag2_bagfile_information']['message_count'] == 3000
    assert [m.data for m in read_messages(tmp_path / 'b')] == [cdr(k) for k in range(3000)]


WRITER = """
import sys, time
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from exo_teleop.bag.process import BagProcess
bag = BagProcess(sys.argv[1])
bag.add_topic('/exo/joint_states', 'sensor_msgs/msg/JointState')
for k in range(2000):
    bag.write('/exo/joint_states', serialize_message(JointState(name=['a'], position=[k])),
              10**9 + k)
bag.flush()
print(bag.pid, flush=True)
time.sleep(60)
"""


def test_a_killed_recorder_still_leaves_a_finished_bag_and_no_writer(tmp_path):
    proc = subprocess.Popen([sys.executable, '-c', WRITER, str(tmp_path / 'b')],
                            stdout=subprocess.PIPE, text=True)
    writer_pid = int(proc.stdout.readline())
    proc.send_signal(signal.SIGKILL)  # the writer may still be importing: the pipe keeps
    # what was written, and its end of file comes after that
    proc.wait(timeout=10)
    deadline = time.monotonic() + 20.0  # it finishes the bag and exits (a liveness bound)
    while time.monotonic() < deadline and os.path.exists(f'/proc/{writer_pid}'):
        time.sleep(0.05)
    assert not os.path.exists(f'/proc/{writer_pid}'), 'the writer process outlived its parent'
    with open(next((tmp_path / 'b').glob('*.mcap')), 'rb') as f:
        summary = make_reader(f).get_summary()  # finished: summary and footer written
    assert summary is not None and summary.statistics.message_count == 2000
    info = yaml.safe_load((tmp_path / 'b' / 'metadata.yaml').read_text())
    assert info['rosbag2_bagfile_information']['message_count'] == 2000
