"""Leader and follower on two "hosts": network namespaces joined by a veth pair.

ns A (leader): teleop_bridge + a probe that publishes /exo/joint_states and records what
comes back; ns B (follower): remote_sim, its wall pushing on the follower from the start.
DDS runs over the veth only: UDPv4 transport (no shared memory), discovery range SUBNET
plus the peer's address as a static peer, inside the namespaces and only there. Root only;
skipped with the reason otherwise. Everything created here is deleted at the end.
"""

import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
import uuid

import pytest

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


PROBE = textwrap.dedent('''
    import json, sys, time
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    from exo_teleop.nodes.common import joint_state
    rclpy.init()
    node = rclpy.create_node('two_host_probe')
    got = {'wrench': [], 'torque': []}
    node.create_subscription(WrenchStamped, '/teleop/follower/wrench',
                             lambda m: got['wrench'].append(m.wrench.force.z), 10)
    node.create_subscription(JointState, '/teleop/feedback_torque',
                             lambda m: got['torque'].append(max(map(abs, m.effort))), 10)
    pub = node.create_publisher(JointState, '/exo/joint_states', 10)
    end = time.monotonic() + float(sys.argv[1])
    while time.monotonic() < end:
        pub.publish(joint_state(node.get_clock().now().to_msg(), [0.0, 0.3, 0.0, 0.6],
                                [0.0] * 4, [0.0] * 4))
        rclpy.spin_once(node, timeout_sec=0.005)
    print(json.dumps({k: [len(v), max(v, default=0.0)] for k, v in got.items()}))
''')


def test_leader_and_follower_talk_over_the_veth_only(two_hosts):
    # the hand of the home posture, 1 cm inside a floor: the follower is pushed up at once
    follower = in_ns('follower', [sys.executable, '-m', 'exo_teleop.nodes.remote_sim',
                                  '--ros-args', '-p', 'wall_point_m:=[0.0, 0.0, 10.0]',
                                  '-p', 'wall_normal:=[0.0, 0.0, -1.0]'])
    bridge = in_ns('leader', [sys.executable, '-m', 'exo_teleop.nodes.teleop_bridge',
                              '--ros-args', '-p', 'passivity:=false'])
    try:
        time.sleep(2.0)
        probe = in_ns('leader', [sys.executable, '-c', PROBE, '12'])
        out, _ = probe.communicate(timeout=60)
        result = json.loads(out.strip().splitlines()[-1])
    finally:
        for proc in (bridge, follower):
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
    # the wall (below every point: normal -z, surface at z = 10 m) pushes the follower down
    # with ~2000 N/m x 10 m; what matters: it crossed from B to A, and the bridge turned it
    # into feedback torque for the leader
    assert result['wrench'][0] > 20, result
    assert result['torque'][0] > 20 and result['torque'][1] > 0.0, result
