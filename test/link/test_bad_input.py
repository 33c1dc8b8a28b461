"""Bad certificates and configurations: one line naming the file and what is wrong, exit
code 2 for a command; under the bridge, the link reported down with that line while the
haptics run (joint states in, zero feedback torque out), no crash."""

import datetime
import subprocess
import sys
import time

import pytest
from rclpy.parameter import Parameter

from exo_teleop.link import certs, deploy


@pytest.fixture(scope='module')
def site(tmp_path_factory):
    d = tmp_path_factory.mktemp('site')
    deploy.make_deployment(d, ['tls/127.0.0.1:7447'], ['127.0.0.1'])
    old = d / 'old'  # an expired leader certificate of this CA
    start = datetime.datetime.now(datetime.timezone.utc) - datetime.timedelta(days=10)
    certs.make_role(d / 'certs', old, 'leader', days=5, not_before=start)
    text = (d / 'leader.json5').read_text()
    (d / 'expired.json5').write_text(text.replace('"certs/leader.', '"old/leader.'))
    (d / 'plain.json5').write_text(text.replace('"tls/127.0.0.1:7447"', '"tcp/127.0.0.1:7447"'))
    (d / 'missing.json5').write_text(text.replace('"certs/leader.pem"', '"certs/absent.pem"'))
    return d


def run(*argv) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *argv], capture_output=True, text=True, timeout=60)


CASES = [('expired.json5', 'leader', 'expired on'),
         ('plain.json5', 'leader', "plaintext endpoint 'tcp/127.0.0.1:7447' refused"),
         ('missing.json5', 'leader', 'certificate file missing'),
         ('leader.json5', 'follower', "issued to 'leader', expected 'follower'"),
         ('absent.json5', 'follower', 'Zenoh configuration file missing')]


@pytest.mark.parametrize('config, side, text', CASES)
def test_the_follower_link_exits_2_with_one_line(site, config, side, text):
    out = run('-m', 'exo_teleop.nodes.teleop_link', '--transport', 'zenoh', '--side',
              'follower', '--name', side, '--zenoh-config', str(site / config))
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1, out
    assert text in lines[0] and ('absent' in config or str(site) in lines[0]), lines


@pytest.mark.parametrize('config, text', [('leader.json5', "issued to 'leader', expected "
                                                          "'follower'"),
                                          ('absent.json5', 'Zenoh configuration file missing')])
def test_remote_sim_on_the_link_exits_2_with_one_line(site, config, text):
    out = run('-m', 'exo_teleop.nodes.remote_sim', '--ros-args', '-p', 'remote:=zenoh',
              '-p', f'zenoh_config:={site / config}')
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1, out
    assert lines[0].startswith('remote_sim: error: zenoh_config: ') and text in lines[0], lines


def test_the_link_commands_exit_2_with_one_line(site, tmp_path):
    cases = [(['router', '--config', str(site / 'leader.json5')], "mode 'client'"),
             (['router', '--config', str(tmp_path / 'none.json5')], 'file missing'),
             (['certs', '--out', str(site / 'certs'), '--ca'], 'a CA key already exists'),
             (['certs', '--out', str(tmp_path), '--role', 'leader'], 'ca.pem: certificate '
              'file missing'),
             (['certs', '--out', str(tmp_path)], 'give either --ca or --role ROLE')]
    for args, text in cases:
        out = run('-m', 'exo_teleop.tools.cli', 'link', *args)
        lines = out.stderr.strip().splitlines()
        assert out.returncode == 2 and len(lines) == 1 and text in lines[0], (args, out)


def test_the_bridge_keeps_the_haptics_and_reports_the_link_down(ros, site):
    from rclpy.executors import SingleThreadedExecutor

    from exo_teleop.nodes.common import joint_state
    from exo_teleop.nodes.teleop_bridge import TeleopBridge
    bridge = TeleopBridge(parameter_overrides=[
        Parameter('remote', value='zenoh'), Parameter('link_priority', value=0),
        Parameter('zenoh_config', value=str(site / 'expired.json5'))])
    torques, diags = [], []
    bridge.pubs['torque'].publish = torques.append
    bridge.pubs['diag'].publish = diags.append
    executor = SingleThreadedExecutor()
    executor.add_node(bridge)
    try:
        end = time.monotonic() + 30.0
        while time.monotonic() < end and bridge.link.status.get('state') != 'down':
            bridge._on_joint_state(joint_state(bridge.get_clock().now().to_msg(),
                                               [0.0, 0.3, 0.0, 0.6], [0.0] * 4, [0.0] * 4))
            executor.spin_once(timeout_sec=0.01)
        for _ in range(50):  # the haptics go on: every joint state answered, with zero
            bridge._on_joint_state(joint_state(bridge.get_clock().now().to_msg(),
                                               [0.0, 0.3, 0.0, 0.6], [0.0] * 4, [0.0] * 4))
        bridge._publish_diagnostics()
    finally:
        executor.remove_node(bridge)
        bridge.close()
        bridge.destroy_node()
    assert bridge.link.status['state'] == 'down' and 'expired on' in \
        bridge.link.status['reason'] and str(site / 'old') in bridge.link.status['reason']
    assert len(torques) >= 50 and all(max(map(abs, t.effort)) == 0.0 for t in torques)
    status = diags[-1].status[0]
    assert status.level == b'\x02' and 'link down' in status.message and \
        'expired on' in status.message, status
