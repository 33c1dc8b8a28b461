"""The leader on one "host", the follower or a third party on another: network namespaces
joined by a veth pair.

ns A (leader): the whole leader graph, `exo-teleop bringup --teleop bridge` (mock hardware,
drivers, observer, controller, admittance, teleop_bridge and its teleop_link), recorded; ns B:
remote_sim, or a plain rclpy client that is not the follower. Both namespaces get the old
two-host settings in the environment (domain 42, discovery SUBNET, the other host as a static
peer): the leader's graph must ignore them and stay host-local, and only the link, configured
by the bridge's remote_* parameters, is on the veth. The other host uses UDPv4 only, as a
separate machine would (network namespaces share /dev/shm, so Fast DDS's shared memory would
otherwise join them without any network). Root only; skipped with the reason otherwise.
Everything created here is deleted at the end.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from netns import ADDR, NS, VETH, ip
from repo_paths import REPO

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone

DOMAIN = 42


def env_for(side: str) -> dict:
    """The DDS settings of one host as the README once gave them for both hosts."""
    peer = ADDR['follower' if side == 'leader' else 'leader']
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET', ROS_STATIC_PEERS=peer,
               FASTDDS_BUILTIN_TRANSPORTS='UDPv4', ROS_DOMAIN_ID=str(DOMAIN))
    return env


def leader_argv(bag, logs, duration_s: float, *extra: str) -> list[str]:
    """The leader bringup; the link is configured by the bridge's parameters only."""
    return [sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup', '--teleop', 'bridge',
            '--duration', str(duration_s), '--record', str(bag), '--log-dir', str(logs),
            '--set', f'teleop_bridge.remote_domain_id={DOMAIN}',
            '--set', f'teleop_bridge.remote_static_peers={ADDR["follower"]}',
            '--set', f'teleop_bridge.remote_interface={ADDR["leader"]}', *extra]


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
    leader = in_ns('leader', leader_argv(bag, tmp_path / 'logs', 6.0, '--config',
                                         str(REPO / 'config' / 'demo.yaml')))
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


THIRD_PARTY = textwrap.dedent("""
    import json, select, sys, time
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.parameter_client import AsyncParameterClient
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger
    FORGED = [3.3, -3.3, 3.3, -3.3]
    rclpy.init()
    node = rclpy.create_node('third_party')
    command = node.create_publisher(JointState, '/exo/command', 10)
    wrench = node.create_publisher(WrenchStamped, '/teleop/follower/wrench', 10)
    # started with the session, so that its imports are done by then; it waits for the
    # line saying the motors are enabled (starved beside the session, importing took 10 s)
    while not select.select([sys.stdin], [], [], 0.0)[0]:
        rclpy.spin_once(node, timeout_sec=0.05)
    sys.stdin.readline()

    def run(seconds, big_wrench):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            msg = JointState(name=['shoulder_1', 'shoulder_2', 'shoulder_3', 'elbow'],
                             effort=FORGED)
            msg.header.stamp = node.get_clock().now().to_msg()
            command.publish(msg)
            if big_wrench:
                w = WrenchStamped()
                w.header.stamp, w.header.frame_id = msg.header.stamp, 'tool'
                w.wrench.force.x = w.wrench.force.y = w.wrench.force.z = 1e4
                wrench.publish(w)
            rclpy.spin_once(node, timeout_sec=0.005)

    def others(endpoints):
        return [e for e in endpoints if e.node_name != 'third_party']

    def visible():
        return {t: types for t, types in node.get_topic_names_and_types()
                if others(node.get_publishers_info_by_topic(t))
                or others(node.get_subscriptions_info_by_topic(t))}
    run(2.0, False)  # discovery, and forged commands only
    seen, waited = visible(), time.monotonic() + 13.0
    while '/teleop/leader/pose' not in seen and time.monotonic() < waited:
        run(1.0, False)  # a slow host discovers later (nothing after 5 s)
        seen = visible()
    run(1.0, False)  # and whatever else the graph would show, a second after the link
    services = [s for s, _ in node.get_service_names_and_types()
                if not s.startswith('/third_party')]
    params = AsyncParameterClient(node, 'motor_driver').wait_for_services(timeout_sec=2.0)
    disable = node.create_client(Trigger, '/motor_driver/disable').wait_for_service(
        timeout_sec=1.0)
    forged_end = time.time()
    waited = time.monotonic() + 10.0  # the link's wrench subscription, discovered
    while wrench.get_subscription_count() == 0 and time.monotonic() < waited:
        run(0.5, False)
    run(4.0, True)  # and a 10 kN follower wrench
    print(json.dumps({'topics': sorted(seen), 'services': services,
                      'nodes': node.get_node_names(), 'motor_driver_parameters': params,
                      'motor_driver_disable': disable, 'forged_end_unix_s': forged_end,
                      'wrench_end_unix_s': time.time()}))
""")


def wait_for_line(proc, text: str, timeout_s: float) -> list[str]:
    """Lines of proc's output up to the one containing text (or fails)."""
    lines, end = [], time.monotonic() + timeout_s
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if text in line:
            return lines
    raise AssertionError(f'no {text!r} in:\n' + ''.join(lines))


def test_a_third_party_on_the_network_reaches_only_the_teleop_topics(two_hosts, tmp_path):
    import numpy as np

    from exo_teleop.tools.report_cmd import load_series
    bag = tmp_path / 'bag'
    limit_nm = 5.0
    # a long session, stopped (SIGINT) a second after the client is done: a slow host's
    # discovery must not push the forged wrench past the end of the recording
    leader = in_ns('leader', leader_argv(bag, tmp_path / 'logs', 120.0, '--mode', 'zero',
                                         '--set', f'teleop_bridge.feedback_torque_limit_nm='
                                         f'{limit_nm}'))
    client = in_ns('follower', [sys.executable, '-c', THIRD_PARTY], stdin=subprocess.PIPE)
    try:
        lines = wait_for_line(leader, 'motors enabled', 90.0)
        seen, _ = client.communicate('motors enabled\n', timeout=90)
        time.sleep(1.0)
        leader.send_signal(signal.SIGINT)
        out, _ = leader.communicate(timeout=60)
    finally:
        for proc in (leader, client):
            if proc.poll() is None:
                proc.kill()
    assert leader.returncode == 0, ''.join(lines) + out
    report = json.loads(seen.strip().splitlines()[-1])
    # the remote side: the link's three topics, nothing of /exo, no driver service/parameter
    assert '/teleop/leader/pose' in report['topics'], report
    assert not [t for t in report['topics'] if t.startswith('/exo')], report
    assert set(report['topics']) <= {'/teleop/leader/joint_states', '/teleop/leader/pose',
                                     '/teleop/follower/wrench'}, report
    # no node of the graph but the link (which the topics above show it reaches; a slow host
    # may not have listed its name yet)
    assert set(report['nodes']) <= {'teleop_link', 'third_party'}, report
    assert not report['services'], report
    assert not report['motor_driver_parameters'] and not report['motor_driver_disable']
    series = load_series(bag)['series']
    truth = series['/mock/truth/joint_states']
    t_unix = np.array(truth['stamp'])
    applied = np.array(truth['values']['effort'])
    # mode zero: no command of the graph makes torque, and the forged one never arrived
    forged = (t_unix > report['forged_end_unix_s'] - 4.0) & (t_unix < report['forged_end_unix_s'])
    assert forged.sum() > 50 and np.abs(applied[forged]).max() < 0.5
    # the forged 10 kN wrench: at most feedback_torque_limit_nm on each joint
    feedback = np.array(series['/teleop/feedback_torque']['values']['effort'])
    assert np.abs(feedback).max() <= limit_nm + 1e-9
    assert np.abs(feedback).max() > 0.9 * limit_nm  # it did arrive, through the link
    command = np.array(series['/exo/command']['values']['effort'])  # mode zero + feedback
    assert np.abs(command).max() <= limit_nm + 1e-9
    # applied: that command, plus only what the driver's own safety adds where the free arm,
    # pushed at 5 N m, overspeeds or reaches a joint limit: damping, which opposes the motion
    # (+0.2: MIT torque quantization)
    velocity = np.array(truth['values']['velocity'])
    above = np.abs(applied) > limit_nm + 0.2
    assert np.all(applied[above] * velocity[above] < 0.0), (
        applied[above], velocity[above])


def test_a_mock_session_sends_nothing_on_the_network_with_the_variables_unset(two_hosts,
                                                                               tmp_path):
    """A user who activated the venv instead of sourcing env.sh (no ROS_AUTOMATIC_DISCOVERY_
    RANGE, no ROS_DOMAIN_ID) runs a mock bringup on a host whose non-loopback interface is
    the veth (with a default route and the multicast route on it): every frame leaving on
    that interface is captured; none may be DDS (RTPS). The capture's own probe datagrams,
    sent to the other namespace, prove that it sees what leaves."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID', 'ROS_STATIC_PEERS')}
    ip('-n', NS['leader'], 'route', 'add', 'default', 'dev', VETH[0])
    capture = subprocess.Popen(['ip', 'netns', 'exec', NS['leader'], sys.executable,
                                str(Path(__file__).parent / 'capture_rtps.py'), '12',
                                ADDR['follower']], stdout=subprocess.PIPE, text=True, env=env)
    time.sleep(0.5)
    leader = subprocess.run(['ip', 'netns', 'exec', NS['leader'], sys.executable, '-m',
                             'exo_teleop.tools.cli', 'bringup', '--duration', '4',
                             '--log-dir', str(tmp_path / 'logs')],
                            capture_output=True, text=True, env=env, timeout=120)
    out, _ = capture.communicate(timeout=60)
    assert leader.returncode == 0, leader.stdout[-2000:] + leader.stderr[-2000:]
    assert 'motors enabled' in leader.stdout
    counts = json.loads(out)
    assert counts['interfaces'] == [VETH[0]], counts
    assert counts['probes'] == 2, counts  # the capture works
    assert counts['rtps_out'] == 0, counts
