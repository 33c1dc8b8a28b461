"""The graph in lockstep (`exo-teleop bringup --lockstep`): the mock stepped inside the loop,
simulated time, deterministic. Control quality is judged here, tightly.

Determinism and a bumpless mode switch, from the recorded bag. Tracking against the offline
simulation is judged by the tracking experiment (test/tools/test_experiment_cmd.py), which
runs the same sessions for every controller.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message

from exo_teleop.bag.reader import read_messages
from exo_teleop.nodes.recorder import message_class
from exo_teleop.tools.report_cmd import load_series

pytestmark = pytest.mark.lockstep

SETTLE_S = 0.5  # simulated time from the start to enabling (bringup.LOCKSTEP_SETTLE_S)
START_S = 1.0  # simulated time of the first cycle (rt_loop.LOCKSTEP_START_S)


def lockstep(tmp_path: Path, name: str, *args: str, timeout_s: float = 240.0) -> dict:
    """Run one lockstep session as fast as it goes; returns the bag and the timeline."""
    bag, logs = tmp_path / f'{name}_bag', tmp_path / f'{name}_logs'
    argv = [sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup', '--lockstep', '--rate',
            '0', '--record', str(bag), '--log-dir', str(logs), *args]
    result = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    timeline = json.loads((logs / 'timeline.json').read_text())
    return {'bag': bag, 'timeline': timeline, 'output': result.stdout}


def messages_by_topic(bag: Path) -> dict:
    """{topic: [(log ns, publish ns, decoded message)]}; decoded because CDR padding bytes
    are undefined (the same message can serialize to other bytes)."""
    out, classes = {}, {}
    for m in read_messages(bag):
        if m.topic == '/diagnostics':  # wall-clock timing of the loop: differs run to run
            continue
        cls = classes.setdefault(m.type, message_class(m.type))
        out.setdefault(m.topic, []).append((m.log_time_ns, m.publish_time_ns,
                                            deserialize_message(m.data, cls)))
    return out


def test_two_runs_with_one_seed_give_the_same_messages(tmp_path):
    args = ('--duration', '2', '--scenario', 'random_smooth', '--mode', 'rbf')
    first = messages_by_topic(lockstep(tmp_path, 'a', *args)['bag'])
    second = messages_by_topic(lockstep(tmp_path, 'b', *args)['bag'])
    other = messages_by_topic(lockstep(tmp_path, 'c', *args,
                                       '--set', 'mock_hardware.seed=7')['bag'])
    assert sorted(first) == sorted(second)
    for topic in ('/exo/joint_states', '/exo/command', '/exo/ft/hand', '/exo/reference',
                  '/mock/truth/joint_states'):
        assert len(first[topic]) > 100, (topic, len(first[topic]))
    for topic in first:
        assert first[topic] == second[topic], topic
    # 2.5 simulated s at 1 kHz = 2500 cycles: a joint state and its command in every cycle
    # but the first (no reply yet), nothing lost
    assert len(first['/exo/joint_states']) == len(first['/exo/command']) == 2499
    # and the seed matters: another arm motion gives other states
    assert first['/exo/joint_states'] != other['/exo/joint_states']


def test_mode_switch_in_lockstep_is_bumpless(tmp_path):
    run = lockstep(tmp_path, 'switch', '--reference', 'trajectory', '--scenario', 'detached',
                   '--mode', 'pd_mo', '--duration', '5', '--at', '4:mode=pd')
    series = load_series(run['bag'])['series']
    switch = run['timeline']['actions_s']['mode=pd']
    cmd, fric = series['/exo/command'], series['/exo/observer/friction']
    # the feed-forward pd drops is large at the switch: a jump would show
    k_fric = int(np.searchsorted(fric['stamp'], switch))
    feedforward_nm = float(np.abs(fric['values']['effort'][k_fric]).max())
    assert feedforward_nm > 1.0, feedforward_nm
    effort = cmd['values']['effort']
    steps = np.abs(np.diff(effort, axis=0)).max(axis=1)
    k = int(np.searchsorted(cmd['stamp'], switch))
    around = steps[k - 5:k + 300]  # the switch and the 0.3 s of the fade after it
    before = steps[k - 1000:k - 5]  # the second before: the loop's own step size
    assert around.max() < max(0.25 * feedforward_nm, 2.0 * before.max()), \
        (around.max(), before.max(), feedforward_nm)
