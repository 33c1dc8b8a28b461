"""Leader and follower on two "hosts": network namespaces joined by a veth pair.

ns A (leader): the whole leader graph, `exo-teleop bringup --teleop bridge` (mock hardware,
drivers, observer, controller, admittance, teleop_bridge), recorded; ns B (follower):
remote_sim, its wall pushing on the follower from the start. The bag of A must show the
follower's wrench (it came over the link) and the feedback torque made from it.
DDS runs over the veth only: UDPv4 transport (no shared memory), discovery range SUBNET
plus the peer's address as a static peer, inside the namespaces and only there. Root only;
skipped with the reason otherwise. Everything created here is deleted at the end.
"""

import os
import shutil
import subprocess
import sys
import uuid

import pytest
from repo_paths import REPO

TAG = uuid.uuid4().hex[:6]
NS = {'leader': f'exo_l_{TAG}', 'follower': f'exo_f_{TAG}'}
VETH = (f'exl{TAG}', f'exf{TAG}')
ADDR = {'leader': '10.231.7.1', 'follower': '10.231.7.2'}


def ip(*args):
    subprocess.run(['ip', *args], check=True, capture_output=True, text=True)


def can_make_namespaces() -> str:
    """'' if this test can run, else why not."""
    if os.geteuid() != 0:
        return 'needs root (ip netns, veth)'
    if shutil.which('ip') is None:
        return 'needs the ip tool (iproute2)'
    probe = f'exo_probe_{TAG}'
    try:
        ip('netns', 'add', probe)
        ip('netns', 'del', probe)
    except (subprocess.CalledProcessError, OSError) as err:
        return f'cannot create a network namespace: {err}'
    return ''


@pytest.fixture
def two_hosts():
    reason = can_make_namespaces()
    if reason:
        pytest.skip(reason)
    try:
        for ns in NS.values():
            ip('netns', 'add', ns)
        ip('link', 'add', VETH[0], 'type', 'veth', 'peer', 'name', VETH[1])
        for (side, ns), dev in zip(NS.items(), VETH, strict=True):
            ip('link', 'set', dev, 'netns', ns)
            ip('-n', ns, 'addr', 'add', f'{ADDR[side]}/30', 'dev', dev)
            ip('-n', ns, 'link', 'set', dev, 'up')
            ip('-n', ns, 'link', 'set', 'lo', 'up')
            ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', dev)
        yield
    finally:
        for ns in NS.values():
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)


def env_for(side: str) -> dict:
    """The DDS settings of one host (a real deployment sets the same)."""
    peer = ADDR['follower' if side == 'leader' else 'leader']
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET', ROS_STATIC_PEERS=peer,
               FASTDDS_BUILTIN_TRANSPORTS='UDPv4', ROS_DOMAIN_ID='42')
    return env


def in_ns(side: str, argv: list[str], **kwargs) -> subprocess.Popen:
    return subprocess.Popen(['ip', 'netns', 'exec', NS[side], *argv], env=env_for(side),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            **kwargs)


def test_leader_graph_and_follower_talk_over_the_veth_only(two_hosts, tmp_path):
    import numpy as np

    from exo_teleop.tools.report_cmd import load_series
    # a wall surface far above with its normal down: the follower is inside it at once
    follower = in_ns('follower', [sys.executable, '-m', 'exo_teleop.nodes.remote_sim',
                                  '--ros-args', '-p', 'wall_point_m:=[0.0, 0.0, 10.0]',
                                  '-p', 'wall_normal:=[0.0, 0.0, -1.0]',
                                  '-p', 'wall_stiffness_n_m:=10.0'])
    bag = tmp_path / 'bag'
    leader = in_ns('leader', [sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup',
                              '--config', str(REPO / 'config' / 'demo.yaml'),
                              '--teleop', 'bridge', '--duration', '10', '--record', str(bag),
                              '--log-dir', str(tmp_path / 'logs')])
    try:
        out, _ = leader.communicate(timeout=120)
    finally:
        if leader.poll() is None:
            leader.kill()
        follower.terminate()
        try:
            follower.wait(timeout=10)
        except subprocess.TimeoutExpired:
            follower.kill()
    assert leader.returncode == 0, out
    series = load_series(bag)['series']
    wrench = series.get('/teleop/follower/wrench')
    assert wrench is not None and len(wrench['t']) > 100, out  # from the other namespace
    torque = series['/teleop/feedback_torque']['values']['effort']
    assert np.abs(torque).max() > 0.1  # and turned into feedback for the exoskeleton
