"""BagWriter alone (no ROS graph): splitting, schema text, metadata of split bags."""

import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import yaml
from rclpy.serialization import serialize_message
from ros_helpers import wait_for
from sensor_msgs.msg import JointState

from exo_teleop.bag.msgdefs import field_types, schema_text
from exo_teleop.bag.reader import read_messages
from exo_teleop.bag.writer import BagWriter

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone


def test_split_by_size_and_duration(tmp_path):
    data = serialize_message(JointState(name=['a'] * 4, position=[1.0] * 4))
    with BagWriter(tmp_path / 'by_size', max_file_bytes=20_000, chunk_size_bytes=4096) as bag:
        bag.add_topic('/exo/joint_states', 'sensor_msgs/msg/JointState')
        for k in range(2000):
            bag.write('/exo/joint_states', data, 1_000_000_000 + k * 1_000_000)
    info = yaml.safe_load((tmp_path / 'by_size' / 'metadata.yaml').read_text())
    info = info['rosbag2_bagfile_information']
    assert len(info['relative_file_paths']) >= 2  # ~20 kB of zstd chunks each
    assert sum(f['message_count'] for f in info['files']) == info['message_count'] == 2000
    times = [m.log_time_ns for m in read_messages(tmp_path / 'by_size')]
    assert times == sorted(times) and len(times) == 2000
    with BagWriter(tmp_path / 'by_time', max_file_duration_s=0.5) as bag:
        bag.add_topic('/exo/joint_states', 'sensor_msgs/msg/JointState')
        for k in range(2000):  # 2 s at 1 kHz -> 4 files of 0.5 s
            bag.write('/exo/joint_states', data, 1_000_000_000 + k * 1_000_000)
    assert len(list((tmp_path / 'by_time').glob('*.mcap'))) == 4


def test_schema_dependencies_depth_first_each_once():
    text = schema_text('geometry_msgs/msg/WrenchStamped')
    names = [line[5:] for line in text.splitlines() if line.startswith('MSG: ')]
    # WrenchStamped: std_msgs/Header, Wrench; Header: builtin_interfaces/Time; Wrench: Vector3
    assert names == ['geometry_msgs/Wrench', 'geometry_msgs/Vector3', 'std_msgs/Header',
                     'builtin_interfaces/Time']
    assert field_types('int8 A=1\nint8 B = 2\nVector3 force # c\nstring[] names', 'pkg') == [
        ('pkg/Vector3', 'pkg/Vector3')]


def test_recorder_process_closes_the_bag_on_sigterm(tmp_path):
    bag = tmp_path / 'term'
    proc = subprocess.Popen([str(Path(sys.executable).parent / 'recorder'), '--ros-args',
                             '-p', f'output:={bag}'], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    # SIGTERM once it records (a fixed 2 s failed twice in a CI run on a slow host: the
    # signal came while it was still importing, before its handler was installed)
    recording = wait_for(lambda: any('recording to' in line for line in lines) or
                         proc.poll() is not None, 60.0)
    proc.send_signal(signal.SIGTERM)
    assert recording and proc.wait(timeout=10) == 0, ''.join(lines)
    reader.join(timeout=10)
    from mcap.reader import make_reader
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        assert make_reader(f).get_summary() is not None  # finished: summary + footer
    assert 'closed' in ''.join(lines)
