"""`exo-teleop rig check`: the steps' verdicts on hand-made replies and interface listings,
the config's names, and the whole check against the mock, correct and miswired."""

import json
import re
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from repo_paths import REPO

from exo_teleop.devices import mit
from exo_teleop.devices.motors import MotorConfig
from exo_teleop.tools import rig_steps as steps
from exo_teleop.tools.rig_cmd import RigCheckParams, load, rig_params

CLI = [sys.executable, '-m', 'exo_teleop.tools.cli', 'rig', 'check']
CONFIGS = [MotorConfig(joint=j, motor_id=i + 1)
           for i, j in enumerate(('shoulder_1', 'shoulder_2', 'shoulder_3', 'elbow'))]


def at_rest(motor_id, **fields):
    values = dict(motor_id=motor_id, p=0.1, v=0.0, t=0.0, temperature_c=30, error=0)
    values.update(fields)
    return mit.MitReply(**values)


# -- the CAN interface, as `ip -details -json link show can0` lists it (iproute2 6.x) ------
IP_CAN0 = json.dumps([{
    'ifindex': 4, 'ifname': 'can0', 'flags': ['NOARP', 'UP', 'LOWER_UP', 'ECHO'],
    'mtu': 16, 'qdisc': 'pfifo_fast', 'operstate': 'UP', 'linkmode': 'DEFAULT',
    'group': 'default', 'txqlen': 10, 'link_type': 'can',
    'linkinfo': {'info_kind': 'can', 'info_data': {
        'ctrlmode': [], 'state': 'ERROR-ACTIVE', 'restart_ms': 100,
        'bittiming': {'bitrate': 1000000, 'sample_point': '0.750', 'tq': 50, 'prop_seg': 7,
                      'phase_seg1': 7, 'phase_seg2': 5, 'sjw': 1, 'brp': 4}}}}])


def test_socketcan_listing_gives_state_and_bit_rate():
    assert steps.socketcan_link(IP_CAN0, 'can0') == {'up': True, 'bitrate': 1000000,
                                                     'state': 'ERROR-ACTIVE'}
    down = json.loads(IP_CAN0)
    down[0].update(flags=['NOARP', 'ECHO'], operstate='DOWN')
    assert steps.socketcan_link(json.dumps(down), 'can0')['up'] is False
    assert steps.socketcan_link(IP_CAN0, 'can1')['state'] == 'absent'


def test_missing_socketcan_interface_names_it_and_the_command():
    step = steps.check_socketcan('nosuchcan7', 1000000)
    assert step.status == 'fail' and 'no network interface nosuchcan7' in step.value
    assert 'ip link set nosuchcan7 up type can bitrate 1000000' in step.fix


# -- motors -----------------------------------------------------------------------------
def test_ids_missing_and_unexpected_are_named():
    answered = {m: at_rest(m) for m in (1, 2, 4)}
    step = steps.check_ids(CONFIGS, answered, list(range(1, 17)))
    assert step.status == 'fail' and '3 (shoulder_3)' in step.value
    answered.update({3: at_rest(3), 9: at_rest(9)})
    step = steps.check_ids(CONFIGS, answered, list(range(1, 17)))
    assert step.status == 'fail' and '[9]' in step.value
    del answered[9]
    assert steps.check_ids(CONFIGS, answered, list(range(1, 17))).status == 'pass'


def test_replies_out_of_range_or_in_error_are_named():
    answered = {c.motor_id: at_rest(c.motor_id) for c in CONFIGS}
    assert steps.check_replies(CONFIGS, answered).status == 'pass'
    answered[2] = at_rest(2, p=12.5)  # pinned at the end of the position range
    answered[3] = at_rest(3, error=3)
    step = steps.check_replies(CONFIGS, answered)
    assert step.status == 'fail'
    assert 'motor 2 (shoulder_2): position +12.50' in step.value
    assert 'motor 3 (shoulder_3): error 3 (over-voltage)' in step.value


def test_zero_names_each_joint_off_the_posture():
    posture = np.array([0.3, 0.8, 0.6, 1.2])
    assert steps.check_zero(posture + 0.01, posture, 0.05).status == 'pass'
    step = steps.check_zero(posture + [0.0, 2.1, 0.0, -0.3], posture, 0.05)
    assert step.status == 'fail'
    assert 'shoulder_2 reads +2.900' in step.value and 'elbow reads +0.900' in step.value
    assert 'shoulder_1' not in step.value and 'ctl zero' in step.fix


# -- config -----------------------------------------------------------------------------
def args_of(*settings, config=REPO / 'config' / 'rig.yaml'):
    return SimpleNamespace(config=str(config), set=list(settings))


def test_rig_config_loads_with_first_run_limits_below_the_papers():
    config = load(args_of())
    assert config['motor_driver']['can_interface'] == 'socketcan'
    assert config['motor_driver']['torque_limit_nm'] <= 20.0 / 2  # the paper's: 20 N m
    assert config['motor_driver']['zero_offset_rad'] == list(rig_params(config).posture_rad)
    assert rig_params(config).pulse_torque_nm < config['motor_driver']['torque_limit_nm']


def test_unknown_rig_check_name_is_refused_with_the_closest():
    with pytest.raises(ValueError,
                       match="rig_check has no parameter 'hold_sec'.*rig_check.hold_s"):
        load(args_of('rig_check.hold_sec=1'))
    with pytest.raises(ValueError, match='rig_check.pulse_torque_nm'):
        rig_params({'rig_check': {'pulse_torque_nm': -1.0}})
    assert RigCheckParams().posture_rad == (0.3, 0.8, 0.6, 1.2)


def test_cli_exits_2_on_an_unknown_setting():
    out = subprocess.run([*CLI, '--hardware', 'mock', '--set', 'mock_hardware.swap_ids=[1,2]'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert 'did you mean mock_hardware.swap_motor_ids' in out.stderr


# -- the whole check on the mock (real time: the mock's plant runs at 1 kHz) -------------
def rig_check(tmp_path, *settings):
    report = tmp_path / 'rig.json'
    argv = [*CLI, '--hardware', 'mock', '--json', str(report)]
    for item in settings:
        argv += ['--set', item]
    out = subprocess.run(argv, capture_output=True, text=True, timeout=180)
    return out, json.loads(report.read_text())


def printed_steps(stdout: str) -> dict:
    """{step: (status, value)} from the printed lines."""
    found = {}
    for line in stdout.splitlines():
        for status in ('PASS', 'FAIL', 'SKIP'):
            head, sep, value = line.partition(f' {status}  ')
            if sep and not line.startswith(' '):
                found[head.strip()] = (status.lower(), value)
    return found


def assert_report_matches_print(out, report):
    printed = printed_steps(out.stdout)
    assert printed == {s['step']: (s['status'], s['value']) for s in report['steps']}
    for s in report['steps']:
        if s['fix']:
            assert f'fix: {s["fix"]}' in out.stdout


@pytest.mark.realtime
def test_correct_mock_passes_every_step(tmp_path):
    out, report = rig_check(tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    assert report['result'] == 'pass' and report['failed'] == []
    names = [s['step'] for s in report['steps']]
    assert names == ['CAN interface', 'motor IDs', 'reply ranges', 'zero offsets',
                     'direction shoulder_1', 'direction shoulder_2', 'direction shoulder_3',
                     'direction elbow', 'F/T elbow', 'F/T hand', 'gravity hold']
    assert_report_matches_print(out, report)


@pytest.mark.realtime
def test_miswired_mock_names_each_fault_with_its_fix(tmp_path):
    """Motors 1 and 2 on each other's joints, motor 3 the other way round, no elbow sensor,
    the hand sensor at 100 Hz: each is named, with its fix, and nothing else fails."""
    out, report = rig_check(tmp_path, 'mock_hardware.swap_motor_ids=[1,2]',
                            'mock_hardware.invert_motor=[3]',
                            'mock_hardware.missing_sensor=elbow',
                            'mock_hardware.sensor_rate_hz=[1000.0,100.0]')
    assert out.returncode == 1, out.stdout + out.stderr
    steps_by_name = {s['step']: s for s in report['steps']}
    assert set(report['failed']) == {'direction shoulder_1', 'direction shoulder_2',
                                     'direction shoulder_3', 'F/T elbow', 'F/T hand',
                                     'gravity hold'}, out.stdout
    swap = steps_by_name['direction shoulder_1']
    assert 'motor 1 moves shoulder_2' in swap['value']
    assert 'motor_driver.motor_ids to [2, 1, 3, 4]' in swap['fix']
    assert 'motor 2 moves shoulder_1' in steps_by_name['direction shoulder_2']['value']
    inverted = steps_by_name['direction shoulder_3']
    assert 'other way round' in inverted['value']
    assert 'motor_driver.direction to [1, 1, -1, 1]' in inverted['fix']
    assert 'no record from' in steps_by_name['F/T elbow']['value']
    # the measured rate of the 100 Hz sensor: records counted over a window of real time
    # (one record more or less with the window's phase: 99-101 Hz)
    hand_text = steps_by_name['F/T hand']['value']
    hand = re.search(r'streams (\d+) Hz, the rig needs 1000 Hz', hand_text)
    assert hand and 95 <= int(hand.group(1)) <= 105, hand_text
    assert 'shoulder_3' in steps_by_name['gravity hold']['value']
    assert_report_matches_print(out, report)


@pytest.mark.realtime
def test_a_rig_whose_cables_run_easier_is_judged_against_its_own_friction(tmp_path):
    """The mock's joints at 0.7 times the model's friction; rig_check's friction set to that
    on shoulder_2 and shoulder_3 and left at the model's on shoulder_1 and the elbow. The
    pulses of the joints whose friction the check knows fit the model; the other two do
    not (in the model, shoulder_1 at the lower friction moves like a motor on the elbow)."""
    coulomb, static, viscous = 1.5, 2.0, 0.8  # the model's (core/friction.py)
    mine = [False, True, True, False]

    def per_joint(model_value):
        return '[' + ','.join(f'{0.7 * model_value if m else model_value:g}' for m in mine) + ']'
    out, report = rig_check(tmp_path, 'mock_hardware.friction_scale=0.7',
                            f'rig_check.friction_coulomb_nm={per_joint(coulomb)}',
                            f'rig_check.friction_static_nm={per_joint(static)}',
                            f'rig_check.friction_viscous_nm_s_rad={per_joint(viscous)}')
    assert out.returncode == 1, out.stdout + out.stderr
    assert set(report['failed']) == {'direction shoulder_1', 'direction elbow'}, out.stdout
    elbow = {s['step']: s for s in report['steps']}['direction elbow']
    assert 'off the model' in elbow['value'] and 'rig_check.friction_coulomb_nm' in elbow['fix']
    assert_report_matches_print(out, report)


def test_a_rig_friction_that_is_not_one_is_refused_naming_it(tmp_path):
    for setting, wanted in (('rig_check.friction_coulomb_nm=[1.5,1.5,1.5]',
                             'rig_check.friction_coulomb_nm'),
                            ('rig_check.friction_static_nm=[1.0,1.0,1.0,1.0]',
                             'rig_check.friction_static_nm'),
                            ('rig_check.friction_viscous_nm_s_rad=[-1.0,0.8,0.8,0.8]',
                             'rig_check.friction_viscous_nm_s_rad')):
        out = subprocess.run([*CLI, '--hardware', 'mock', '--set', setting],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 2 and wanted in out.stderr, (setting, out.stderr)


@pytest.mark.parametrize('field, value', [('scan_max_id', 0), ('scan_max_id', 0x7FF),
                                          ('can_bitrate', 0), ('pulse_torque_nm', -1.0)])
def test_a_rig_check_setting_out_of_range_is_refused_naming_it(field, value):
    with pytest.raises(ValueError, match=f'rig_check.{field}'):
        RigCheckParams(**{field: value})
