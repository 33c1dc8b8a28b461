"""`exo-teleop sim`: JSON contract, figures, saved series, errors."""

import json
import subprocess
import sys

import numpy as np


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, '-m', 'exo_teleop.tools.cli', 'sim', *args],
                          capture_output=True, text=True, timeout=300, cwd=cwd)


def test_json_is_the_only_stdout_and_has_the_fixed_keys(tmp_path):
    out = run_cli('tracking', '--controller', 'pd', '--duration', '2', '--json',
                  '--plot', str(tmp_path), '--save', str(tmp_path / 'series.npz'))
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert set(result) == {'scenario', 'controller', 'config', 'metrics'}
    assert result['scenario'] == 'tracking' and result['controller'] == 'pd'
    assert set(result['metrics']) == {'task_rms_m', 'task_rms_last5_m', 'task_max_m',
                                      'joint_rms_rad'}
    assert len(result['metrics']['joint_rms_rad']) == 4
    assert result['config']['duration_s'] == 2.0
    assert (tmp_path / 'tracking.png').stat().st_size > 10_000
    series = np.load(tmp_path / 'series.npz')
    assert series['pd/q'].shape == (2000, 4)


def test_scenario_metric_keys(tmp_path):
    keys = {
        'transparency': {'interaction_force_rms_N', 'interaction_torque_rms_Nm'},
        'estimation': {'t10_s', 'rms_error_Nm'},
        'transparency-compare': {'interaction_force_rms_N'},
    }
    for scenario, expected in keys.items():
        out = run_cli(scenario, '--duration', '1.5', '--json', '--save',
                      str(tmp_path / f'{scenario}.csv'))
        assert out.returncode == 0, out.stderr
        metrics = json.loads(out.stdout)['metrics']
        assert expected <= set(metrics), scenario
        if scenario == 'transparency':
            assert set(metrics['interaction_force_rms_N']) == {'on', 'off'}
        if scenario == 'estimation':
            assert set(metrics['t10_s']) == {'mo', 'rbf'}
        if scenario == 'transparency-compare':
            assert set(metrics['interaction_force_rms_N']) == {'zero', 'pd', 'pd_mo', 'rbf'}
        header = (tmp_path / f'{scenario}.csv').read_text().splitlines()[0]
        assert 'tau_ext[0]' in header


def test_bad_config_is_a_one_line_error(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('rbf: {widht: 1.0}\n')
    out = run_cli('tracking', '--config', str(bad), '--duration', '1')
    assert out.returncode == 2
    assert 'widht' in out.stderr and 'Traceback' not in out.stderr
    assert out.stderr.count('\n') == 1
    out = run_cli('nowhere')
    assert out.returncode == 2 and 'Traceback' not in out.stderr
