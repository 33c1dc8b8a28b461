"""The graph in lockstep (`exo-teleop bringup --lockstep`): the mock stepped inside the loop,
simulated time, deterministic. Control quality is judged here, tightly.

A bumpless mode switch, from the recorded bag. Determinism (the same messages from two runs
with one seed) and tracking against the offline simulation are judged on the experiments'
sessions (test/tools/test_experiment_cmd.py), which run the same bringup.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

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


def test_pd_mo_at_rest_holds_still_without_hunting(tmp_path):
    """pd_mo, the reference at rest, nobody in the cuffs: the joints' static friction holds
    them, and the command stays at the gravity torque. Fed forward at rest, the observer's
    residual integrates the PD term against static friction until the joint breaks away and
    sticks again: with controller.friction_ff_speed_rad_s 0 (the feed-forward always full) the
    command swings 2-5 N m peak to peak (the model's static friction is 2 N m)."""
    run = lockstep(tmp_path, 'rest', '--mode', 'pd_mo', '--scenario', 'idle', '--duration', '4')
    series = load_series(run['bag'])['series']
    cmd, state = series['/exo/command'], series['/exo/joint_states']
    steady = cmd['stamp'] > cmd['stamp'][0] + 2.0
    swing_nm = np.ptp(cmd['values']['effort'][steady], axis=0)
    assert np.all(swing_nm < 0.3), swing_nm
    moved_rad = np.ptp(state['values']['position'][state['stamp'] > state['stamp'][0] + 2.0],
                       axis=0)
    assert np.all(moved_rad < 1e-4), moved_rad
