"""Three hosts and an intruder, each a network namespace (test/link/netstar.py): the
leader (a mock bringup whose teleop_bridge has `remote: zenoh`), the router's host (the hub,
`exo-teleop link router`), the follower (remote_sim on that host's graph with
`teleop_link --side follower` beside it, as on a robot) and an intruder on the router's
network. Root only; skipped otherwise.

One session, in phases: the link works (`exo-teleop link status` and `ctl status` on the
leader's host show it up, with its peer, round trip and certificates) and the intruders are
kept out (ACL on); the router is killed (the feedback fades) and started again without its
ACL (the link resumes; now the intruder's wrenches reach the leader's link and are refused
there, by reason). The follower's host
reaches the router through the TCP relay (link/relay.py, on the hub: RELAY_DELAY_MS each way),
as across a WAN: the link's own round trip shows it. A capture on the hub's interfaces holds
the whole session: TLS records only, no pose in the clear."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from intruder import FORGED_FORCE_N
from netstar import HUB_ADDR, NS, Output, in_ns, stop
from repo_paths import REPO
from ros_helpers import judged_on_a_working_host, workload_now_s

from exo_teleop.link import certs, deploy
from exo_teleop.realtime import fifo_preexec

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone

HERE = Path(__file__).parent
PORT = 7447
RELAY_PORT = 7448  # on the hub, towards the follower's host: the relay, then the router
RELAY_DELAY_MS = 25.0  # each way: the link's round trip gains 50 ms
LINK_TIMEOUT_S, FADE_DOWN_S = 0.1, 0.05  # teleop_bridge's defaults


def make_files(d: Path) -> Path:
    """The deployment: the router on every hub address, each client to its own; intruders'
    files (no certificate; another CA with CN=follower; this CA with CN=viewer)."""
    endpoints = [f'tls/{addr}:{PORT}' for addr in HUB_ADDR.values()]
    deploy.make_deployment(d, endpoints, list(HUB_ADDR.values()),
                           names=('router', 'leader', 'follower', 'viewer'))
    deploy.write_config('router', d / 'router_open.json5', endpoints, acl=False)
    for host in ('leader', 'follower'):
        deploy.write_config(host, d / f'{host}.json5', f'tls/{HUB_ADDR[host]}:{PORT}')
    deploy.write_config('follower', d / 'follower_relayed.json5',
                        f'tls/{HUB_ADDR["follower"]}:{RELAY_PORT}')
    intruder = f'tls/{HUB_ADDR["intruder"]}:{PORT}'
    deploy.write_config('follower', d / 'viewer.json5', intruder)
    text = (d / 'viewer.json5').read_text()
    (d / 'viewer.json5').write_text(text.replace('certs/follower.', 'certs/viewer.'))
    certs.make_ca(d / 'rogue')
    certs.make_role(d / 'rogue', d / 'rogue', 'follower', hosts=list(HUB_ADDR.values()))
    (d / 'rogue.json5').write_text(text.replace('"certs/follower.', '"rogue/follower.'))
    (d / 'nocert.json5').write_text('\n'.join(
        line for line in text.splitlines() if 'connect_certificate' not in line and
        'connect_private_key' not in line))
    return d


def env_of(domain: int) -> dict:
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')


def router(d: Path, config: str) -> tuple:
    proc = in_ns('hub', [sys.executable, '-m', 'exo_teleop.tools.cli', 'link', 'router',
                         '--config', str(d / config)], preexec_fn=fifo_preexec(25))
    out = Output(proc)
    return proc, out, out.wait_for('listening on', 60.0)


def relay() -> tuple:
    """The relay on the hub: the follower's host's address, RELAY_PORT -> the router."""
    addr = HUB_ADDR['follower']
    proc = in_ns('hub', [sys.executable, '-m', 'exo_teleop.link.relay', '--listen',
                         f'{addr}:{RELAY_PORT}', '--upstream', f'{addr}:{PORT}',
                         '--delay-ms', str(RELAY_DELAY_MS), '--jitter-ms', '1'],
                 preexec_fn=fifo_preexec(25))
    out = Output(proc)
    out.wait_for('relay: listening', 30.0)
    return proc, out


def intruder(d: Path, *args: str, host: str = 'intruder') -> dict:
    proc = in_ns(host, [sys.executable, str(HERE / 'intruder.py'), args[0],
                        str(d / args[1]), *args[2:]])
    try:
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return json.loads(out.strip().splitlines()[-1])


def cli(domain: int, *args) -> subprocess.CompletedProcess:
    """`exo-teleop ARGS` on the leader's host."""
    return subprocess.run(['ip', 'netns', 'exec', NS['leader'], sys.executable, '-m',
                           'exo_teleop.tools.cli', *args], capture_output=True, text=True,
                          timeout=60, env=env_of(domain))


def until_up(domain: int, *args: str, timeout_s: float = 40.0) -> subprocess.CompletedProcess:
    """`exo-teleop ARGS` again until it shows the link up with a round trip (or timeout_s):
    a command at normal scheduling on this host, beside a session whose processes are all
    SCHED_FIFO, can take several seconds to discover them."""
    end = time.monotonic() + timeout_s
    while True:
        out = cli(domain, *args, '--timeout', '5')
        if ('link        up' in out.stdout and 'round trip not' not in out.stdout) or \
                time.monotonic() > end:
            return out
        time.sleep(1.0)


def read_bag(bag: Path) -> dict:
    """Per topic: (log times [unix s], CDR bytes)."""
    from exo_teleop.bag.reader import read_messages
    out = {}
    for m in read_messages(bag):
        t, data = out.setdefault(m.topic, ([], []))
        t.append(m.log_time_ns * 1e-9)
        data.append(m.data)
    return out


def decoded(bag: dict, topic: str, cls) -> list:
    from rclpy.serialization import deserialize_message
    return [deserialize_message(data, cls) for data in bag[topic][1]]


def test_three_hosts_and_an_intruder(star, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    d = make_files(tmp_path / 'site')
    domain = int(os.environ['ROS_DOMAIN_ID'])
    workload_s = workload_now_s()
    thin = []  # counts too small to judge by: a host that starved the session (end of test)

    def enough(count: int, wanted: int, what: str) -> None:
        if count <= wanted:
            thin.append(f'{what}: {count}, over {wanted} wanted')
    capture = in_ns('hub', [sys.executable, str(HERE / 'capture_tls.py'), str(tmp_path / 'cap')],
                    preexec_fn=fifo_preexec(20))
    Output(capture).wait_for('capture: ready', 30.0)
    hub, hub_out, _ = router(d, 'router.json5')
    wan, wan_out = relay()
    # the robot's host as a robot has it: its own graph (remote_sim), and the project's link
    # beside it (teleop_link --side follower), host-local there; through the relay
    follower_link = in_ns('follower', [
        sys.executable, '-m', 'exo_teleop.nodes.teleop_link', '--transport', 'zenoh',
        '--side', 'follower', '--zenoh-config', str(d / 'follower_relayed.json5')],
        env=env_of(domain + 1), preexec_fn=fifo_preexec(25))
    follower_link_out = Output(follower_link)
    follower = in_ns('follower', [
        sys.executable, '-m', 'exo_teleop.nodes.remote_sim', '--ros-args',
        '-p', 'wall_point_m:=[0.0, 0.0, 10.0]', '-p', 'wall_normal:=[0.0, 0.0, -1.0]',
        '-p', 'wall_stiffness_n_m:=10.0'], env=env_of(domain + 1),
        preexec_fn=fifo_preexec(25))
    follower_out = Output(follower)
    probe = in_ns('follower', [sys.executable, str(HERE / 'pose_probe.py'), '300',
                               str(FORGED_FORCE_N)], env=env_of(domain + 1),
                  preexec_fn=fifo_preexec(20))  # beside the session: not starved
    probe_out = Output(probe)
    bag = tmp_path / 'bag'
    leader = in_ns('leader', [
        sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup', '--teleop', 'bridge',
        '--config', str(REPO / 'config' / 'demo.yaml'), '--duration', '300',
        '--record', str(bag), '--log-dir', str(tmp_path / 'logs'),
        '--set', 'teleop_bridge.remote=zenoh',
        '--set', f'teleop_bridge.zenoh_config={d / "leader.json5"}'], env=env_of(domain))
    leader_out = Output(leader)
    try:
        leader_out.wait_for('motors enabled', 120.0)
        link = until_up(domain, 'link', 'status')
        ctl = until_up(domain, 'ctl', 'status')
        # phase 1, ACL on: who gets in
        nocert = intruder(d, 'connect', 'nocert.json5')
        rogue = intruder(d, 'connect', 'rogue.json5')
        viewer_s = time.time()
        viewer = intruder(d, 'inject', 'viewer.json5', '3')
        # phase 2: the router goes away, and comes back without its ACL
        killed_s = time.time()
        stop(hub, signal.SIGKILL)
        time.sleep(2.0)
        restart_s = time.time()
        hub, hub_out, back_s = router(d, 'router_open.json5')
        time.sleep(3.0)
        open_viewer = intruder(d, 'inject', 'viewer.json5', '3', '--replay')
        time.sleep(2.0)
    finally:
        stop(leader, signal.SIGINT, 90.0)
        stop(probe, signal.SIGINT)
        stop(follower, signal.SIGINT)
        stop(follower_link, signal.SIGINT)
        stop(wan)
        stop(hub)
        stop(capture, timeout_s=60.0)
    logs = leader_out.text()
    assert leader.returncode == 0, logs[-3000:]
    # the link as the operator sees it on the leader's host
    lines = link.stdout.splitlines()
    up = [line for line in lines if line.startswith('link        up, peer follower, round trip ')]
    assert up and up[0].endswith('ms p50 / p99'), link
    rtt_p50_ms = float(up[0].split('round trip ')[1].split(' / ')[0])
    # the relay's two crossings, and not much more (loopback within the namespaces)
    assert 2 * RELAY_DELAY_MS <= rtt_p50_ms < 2 * RELAY_DELAY_MS + 30.0, link.stdout
    relayed = json.loads(wan_out.text().strip().splitlines()[-1].split('relay: ', 1)[1])
    assert relayed['connections'] >= 2 and relayed['chunks'] > 1000, relayed  # and resumed
    assert any(line.startswith('certs       days left: own 365, peer 365') for line in lines), \
        link.stdout
    assert 'refused     none' in lines, link.stdout
    assert ctl.returncode == 0 and 'link        up, peer follower' in ctl.stdout, ctl
    assert not nocert['connected'] and not rogue['connected'], (nocert, rogue)
    assert viewer['wrenches'] > 50 and viewer['heard_genuine'] == 0, viewer
    b = read_bag(bag)
    wrench_t = np.array(b['/teleop/follower/wrench'][0])
    wrenches = decoded(b, '/teleop/follower/wrench', WrenchStamped)
    # the follower's wrench crossed, became feedback torque, and none of the intruder's did
    assert (wrench_t < killed_s).any(), (follower_out.text()[-2000:] +
                                         follower_link_out.text()[-2000:])
    enough(int((wrench_t < killed_s).sum()), 200, 'follower wrenches before the router loss')
    assert not [w for w in wrenches if w.wrench.force.x == FORGED_FORCE_N]
    torque_t = np.array(b['/teleop/feedback_torque'][0])
    torque = np.array([m.effort for m in decoded(b, '/teleop/feedback_torque', JointState)])
    assert np.abs(torque[torque_t < killed_s]).max() > 0.1
    # none of the viewer's poses reached the follower's graph, the leader's did
    counts = json.loads(probe_out.text().strip().splitlines()[-1])
    assert counts['poses'] > 0 and counts['forged'] == 0, counts
    enough(counts['poses'], 200, "the leader's poses on the follower's graph")
    assert counts['first_unix_s'] < viewer_s, counts  # it was listening meanwhile
    # router loss: the feedback faded within fade_down_s + 20 ms of the link's timeout
    last = wrench_t[wrench_t < killed_s + 0.5].max()
    zero_by = last + LINK_TIMEOUT_S + FADE_DOWN_S + 0.02
    after = (torque_t > zero_by) & (torque_t < restart_s)
    if after.sum() > 100:  # the loop ran: the fade is judged on what it published
        assert np.abs(torque[after]).max() == 0.0, (last, killed_s)
    else:  # a loop the host stopped could not fade (a CI run at 3x: one cycle in 1.4 s)
        enough(int(after.sum()), 100, 'feedback torques between the fade and the restart '
               f'(largest {np.abs(torque[after]).max() if after.any() else 0.0:.2f} N m)')
    # and resumed within 2 s of the router's restart (its 'listening' line, as this process
    # read it), without restarting the bridge
    resumed = wrench_t[wrench_t > restart_s]
    assert len(resumed) and resumed[0] - back_s < 2.0, (resumed[0] - restart_s,
                                                        back_s - restart_s)
    enough(len(resumed), 100, 'follower wrenches after the restart')
    # without the ACL the viewer's wrenches reached the leader's link: refused there
    assert open_viewer['matched'] and open_viewer['replays'] > 20, open_viewer
    reports = [({v.key: v.value for v in st.values}, t) for msg, t in
               zip(decoded(b, '/diagnostics', DiagnosticArray), b['/diagnostics'][0],
                   strict=True) for st in msg.status if st.name == 'teleop_bridge: link']
    values = reports[-1][0]
    timeline = [(round(t - restart_s, 2), v['link_refused_unsigned'], v['samples'])
                for v, t in reports]
    enough(open_viewer['wrenches'], 50, "the viewer's forged wrenches (an intruder at normal "
           'scheduling that the host starves puts few: 5 in 3 s once, against about 300)')
    if open_viewer['wrenches'] >= 50:
        assert int(values['link_refused_unsigned']) >= 0.9 * open_viewer['wrenches'], timeline
    refused = {k[len('link_refused_'):]: int(v) for k, v in values.items()
               if k.startswith('link_refused_')}
    # every replay is refused: as replayed, or as stale where the intruder (normal
    # scheduling, beside the real-time processes) put it again over max_age_s after its
    # stamp (a CI run at 2.1x: 732 of 1366 replays counted replayed)
    whole = f'refused {refused}, intruder {open_viewer}'  # a str: pytest cuts a dict's repr
    assert refused['replayed'] >= 0.9 * open_viewer['replays_fresh'], whole
    enough(open_viewer['replays_fresh'], 20, 'replays put again within 0.5 s of their stamp')
    assert refused['replayed'] + refused['stale'] >= 0.9 * open_viewer['replays'], whole
    assert values['link_peer'] == 'follower' and float(values['link_rtt_ms_p50']) > 0.0
    # nothing in the clear: every connection through the hub is TLS records from its start,
    # and none of the leader's poses (their CDR bytes, from the bag) is in any of them
    flows = json.loads((tmp_path / 'cap' / 'flows.json').read_text())
    flows = [f for f in flows if f['from_syn']]
    assert len(flows) >= 6, flows  # leader, follower, viewer x 2 routers, both ways
    from capture_tls import tls_records_only
    streams = [(tmp_path / 'cap' / f['file']).read_bytes() for f in flows]
    parsed = [tls_records_only(s, f['holes']) for s, f in zip(streams, flows, strict=True)]
    assert all(ok for ok, _ in parsed), list(zip(flows, parsed, strict=True))
    total = sum(f['bytes'] for f in flows)
    assert sum(f['missed'] for f in flows) < 0.01 * total, flows  # the capture kept up
    assert sum(n for _, n in parsed) > 1000
    poses = b['/teleop/leader/pose'][1]
    enough(len(poses), 200, "the leader's poses in the bag")
    joined = b''.join(streams)
    assert poses and not [p for p in poses[::10] if p in joined]

    def check():
        assert not thin, thin
    judged_on_a_working_host(check, "the three hosts' counts", before_s=workload_s)


BRIDGE_FORCE_N = 4.0  # the standard bridge's wrench: force x, in frame tool


def test_without_signatures_a_standard_bridge_moves_the_arm_and_the_acl_still_stops_a_viewer(
        star, tmp_path):
    """`require_signature: false` on the leader, the router's ACL on: a CN=follower client on
    the follower's host that puts plain CDR wrenches without a proof (as zenoh-bridge-ros2dds
    does) is fed back as torque; the viewer's wrenches from the intruder's host are still
    stopped, by the ACL."""
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    d = make_files(tmp_path / 'site')
    domain = int(os.environ['ROS_DOMAIN_ID'])
    hub, _, _ = router(d, 'router.json5')
    bag = tmp_path / 'bag'
    leader = in_ns('leader', [
        sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup', '--teleop', 'bridge',
        '--config', str(REPO / 'config' / 'demo.yaml'), '--duration', '300',
        '--record', str(bag), '--log-dir', str(tmp_path / 'logs'),
        '--set', 'teleop_bridge.remote=zenoh', '--set', 'teleop_bridge.require_signature=false',
        '--set', f'teleop_bridge.zenoh_config={d / "leader.json5"}'], env=env_of(domain))
    leader_out = Output(leader)
    try:
        leader_out.wait_for('motors enabled', 120.0)
        viewer = intruder(d, 'inject', 'viewer.json5', '3')
        bridge_s = time.time()
        bridged = intruder(d, 'inject', 'follower.json5', '4', '--force', str(BRIDGE_FORCE_N),
                           host='follower')
        bridge_end_s = time.time()
        time.sleep(1.0)
    finally:
        stop(leader, signal.SIGINT, 90.0)
        stop(hub)
    logs = leader_out.text()
    assert leader.returncode == 0, logs[-3000:]
    compose_log = (tmp_path / 'logs' / 'compose.log').read_text()
    assert "require_signature: false: the follower's samples are not" in compose_log  # said
    assert bridged['matched'] and bridged['wrenches'] > 100, bridged
    b = read_bag(bag)
    forces = [w.wrench.force.x for w in decoded(b, '/teleop/follower/wrench', WrenchStamped)]
    assert forces.count(BRIDGE_FORCE_N) >= 0.8 * bridged['wrenches'], (len(forces), bridged)
    assert FORGED_FORCE_N not in forces and viewer['wrenches'] > 50, viewer
    torque_t = np.array(b['/teleop/feedback_torque'][0])
    torque = np.array([m.effort for m in decoded(b, '/teleop/feedback_torque', JointState)])
    during = (torque_t > bridge_s + 1.0) & (torque_t < bridge_end_s - 0.5)
    assert during.sum() > 100 and np.abs(torque[during]).max() > 0.05, during.sum()
