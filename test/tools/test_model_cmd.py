"""`exo-teleop model` and `exo-teleop urdf`: the command-line contract."""

import json
import subprocess
import sys

import numpy as np
import pytest
import reference_model as ref


def run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'exo_teleop.tools.cli', *args],
                          capture_output=True, text=True, timeout=60)


def test_model_json_contract_and_values():
    q = np.array([0.2, 0.4, -0.3, 1.1])
    qd = np.array([0.1, -0.2, 0.3, 0.4])
    out = run_cli('model', '--q', ','.join(map(str, q)), '--qd', ','.join(map(str, qd)),
                  '--json')
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert set(result) >= {'M', 'g', 'Cqd', 'fk', 'J', 'violations'}
    assert set(result['fk']) == {'link_1', 'link_2', 'link_3', 'link_4',
                                 'elbow_ft', 'hand_ft', 'hand'}
    np.testing.assert_allclose(result['M'], ref.mass_matrix(q), atol=1e-9)
    np.testing.assert_allclose(result['g'], ref.gravity_torque(q), atol=1e-9)
    np.testing.assert_allclose(result['Cqd'], ref.coriolis_vector(q, qd), atol=1e-9)
    np.testing.assert_allclose(np.array(result['fk']['hand'])[:3, 3], ref.point(q, 'hand'),
                               atol=1e-12)
    np.testing.assert_allclose(result['J']['elbow_ft'],
                               ref.point_jacobian(q, *ref.POINTS['elbow_ft']), atol=1e-12)
    assert np.shape(result['J']['hand_ft']) == (6, 4)
    assert result['violations'][0]['link'] == 'link_1'


def test_negative_values_are_accepted_after_the_option():
    out = run_cli('model', '--q', '-0.5,0,0,0.1', '--json')
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)['q'] == [-0.5, 0.0, 0.0, 0.1]


def test_check_prints_report_and_exits_zero():
    out = run_cli('model', '--check')
    assert out.returncode == 0
    assert 'link_1: VIOLATION' in out.stdout and 'link_2: ok' in out.stdout


def test_readable_table_without_json():
    out = run_cli('model', '--q', '0,0.3,0,0.6')
    assert out.returncode == 0 and 'M(q)' in out.stdout and 'hand' in out.stdout


@pytest.mark.parametrize('value', ['1,2,3', '1,2,x,4', '1,2,nan,4', '1,2,3,4,5'])
def test_bad_joint_vector_is_a_one_line_error_with_exit_2(value):
    out = run_cli('model', '--q', value)
    assert out.returncode == 2
    assert out.stderr.count('\n') == 1 and '--q' in out.stderr
    assert 'Traceback' not in out.stderr


def test_urdf_to_stdout_matches_checked_in_file():
    from repo_paths import REPO
    out = run_cli('urdf', '--out', '-')
    assert out.returncode == 0
    assert out.stdout == (REPO / 'config' / 'exo.urdf').read_text()
