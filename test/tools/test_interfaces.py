"""The interface reference (docs/interfaces.md) and the declared names (exo_teleop/
interfaces.json) are what the nodes declare; a name that is not declared is refused by
`bringup --set`, `--config` and `ctl param`, naming the closest one, exit 2, before anything
starts."""

import json
import subprocess
import sys

import pytest
from repo_paths import REPO

from exo_teleop.core.tables import default_limits
from exo_teleop.tools.interface_notes import NODE_ROLES, TOPICS

EXO = [sys.executable, '-m', 'exo_teleop.tools.cli']
REGISTRY = REPO / 'exo_teleop' / 'interfaces.json'


def test_the_reference_and_the_declared_names_are_the_codes():
    out = subprocess.run([sys.executable, '-m', 'exo_teleop.tools.interfaces', '--check'],
                         capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr[-3000:]


def test_the_declared_names_hold_the_drivers_limits_as_the_tables_give_them():
    nodes = json.loads(REGISTRY.read_text())
    limits = default_limits()
    torque = nodes['motor_driver']['torque_limit_nm']
    assert torque['default'] == limits.torque_limit_nm and not torque['read_only']
    assert torque['unit'] == 'N m' and torque['type'] == 'float'
    rate = nodes['motor_driver']['rate_hz']
    assert rate['read_only'] and (rate['min'], rate['max']) == (1.0, 5000.0)
    assert nodes['motor_driver']['q_max_rad']['default'] == limits.q_max_rad.tolist()
    assert set(NODE_ROLES) == set(nodes)


def test_every_topic_of_the_reference_has_its_frame_rate_and_fields():
    text = (REPO / 'docs' / 'interfaces.md').read_text()
    table = [line for line in text.splitlines() if line.startswith('| `/')]
    topics = {line.split('`')[1] for line in table}
    assert topics == set(TOPICS), (topics ^ set(TOPICS))
    for line in table:
        cells = [c.strip() for c in line.split('|')[1:-1]]
        assert all(cells), line  # type, publishers, subscribers, frame, rate, carries


@pytest.mark.parametrize('setting, says', [
    ('controller.kp_nm_rads=1', "controller has no parameter 'kp_nm_rads'; did you mean "
                                'controller.kp_nm_rad?'),
    ('controler.kp_nm_rad=1', "no node 'controler'; did you mean controller?"),
    ('nosuchnode.x=1', "no node 'nosuchnode'"),
])
def test_a_set_naming_an_undeclared_name_is_refused_before_anything_starts(setting, says,
                                                                          tmp_path):
    out = subprocess.run([*EXO, 'bringup', '--set', setting, '--log-dir', str(tmp_path / 'l')],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and says in out.stderr, out.stderr
    assert 'started' not in out.stdout and not (tmp_path / 'l').exists(), out.stdout


def test_a_config_file_naming_an_undeclared_parameter_is_refused(tmp_path):
    config = tmp_path / 'lab.yaml'
    config.write_text('motor_driver:\n  ros__parameters:\n    torque_limit_nn: 5.0\n')
    out = subprocess.run([*EXO, 'bringup', '--config', str(config)], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2, out.stderr
    assert f'--config {config}: motor_driver has no parameter' in out.stderr
    assert 'did you mean motor_driver.torque_limit_nm?' in out.stderr


def test_ctl_param_set_of_an_undeclared_name_is_refused_without_a_session():
    out = subprocess.run([*EXO, 'ctl', 'param', 'set', 'controller', 'kp_nm_rads', '1.0'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stderr
    assert "did you mean controller.kp_nm_rad?" in out.stderr
