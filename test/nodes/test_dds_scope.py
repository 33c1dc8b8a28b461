"""The exoskeleton's graph is host-local whatever the ROS variables say (nodes/dds_scope.py);
the teleop link's datagrams (nodes/teleop_link.py)."""

import os
import socket
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest
from ros_helpers import sockets_of

from exo_teleop.nodes import link_datagrams
from exo_teleop.nodes.dds_scope import (
    OPT_IN_VAR,
    PROFILE_VAR,
    host_local_env,
    remote_env,
)

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone

NS = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
NETWORK_ENV = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_STATIC_PEERS': '10.1.2.3',
               'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4', 'ROS_DOMAIN_ID': '42'}


def profile(env) -> ET.Element:
    return ET.parse(env[PROFILE_VAR]).getroot()


def test_the_graph_ignores_network_variables():
    env = dict(NETWORK_ENV)
    summary = host_local_env(env)
    assert 'host-local' in summary and 'domain 42' in summary
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'  # rmw keeps the profile
    assert 'ROS_STATIC_PEERS' not in env and 'FASTDDS_BUILTIN_TRANSPORTS' not in env
    root = profile(env)
    kinds = {d.find('p:transport_id', NS).text: d.find('p:type', NS).text
             for d in root.iter(f'{{{NS["p"]}}}transport_descriptor')}
    assert sorted(kinds.values()) == ['UDPv4']  # no shared memory (dds_scope docstring)
    whitelist = [a.text for a in root.iter(f'{{{NS["p"]}}}address')]
    assert set(whitelist) == {'127.0.0.1'}  # whitelist, unicast locator, initial peer
    assert root.find('.//p:useBuiltinTransports', NS).text == 'false'
    assert root.find('.//p:metatrafficMulticastLocatorList', NS) is None


def test_opting_in_keeps_the_variables_and_says_what_it_exposes():
    env = dict(NETWORK_ENV, **{OPT_IN_VAR: '1'})
    summary = host_local_env(env)
    assert 'ON THE NETWORK' in summary and 'command the motors' in summary
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET' and PROFILE_VAR not in env


def test_the_remote_side_is_configured_by_the_bridge_parameters_only():
    inherited = dict(NETWORK_ENV, ROS_STATIC_PEERS='10.9.9.9', **{OPT_IN_VAR: '1'})
    env = remote_env(inherited, 7, 'SUBNET', '192.168.5.2; 192.168.5.3', '')
    assert env['ROS_DOMAIN_ID'] == '7' and env['ROS_STATIC_PEERS'] == '192.168.5.2;192.168.5.3'
    assert env['FASTDDS_BUILTIN_TRANSPORTS'] == 'UDPv4' and OPT_IN_VAR not in env
    env = remote_env(inherited, 7, 'SUBNET', '', '192.168.5.1')
    assert 'ROS_STATIC_PEERS' not in env
    assert [a.text for a in profile(env).iter(f'{{{NS["p"]}}}address')] == ['192.168.5.1']
    local = remote_env(inherited, 8, 'LOCALHOST', '', '')  # a follower simulated here
    assert local['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'


@pytest.mark.parametrize('args,field', [
    ((300, 'SUBNET', '', ''), 'remote_domain_id'),
    ((1, 'WAN', '', ''), 'remote_discovery_range'),
    ((1, 'SUBNET', '10.0.0.1;robot', ''), 'remote_static_peers'),
    ((1, 'SUBNET', '', 'eth0'), 'remote_interface'),
])
def test_bad_remote_settings_name_the_parameter(args, field):
    with pytest.raises(ValueError, match=field):
        remote_env({}, *args)


def udp_local_addresses(pid: int) -> set[str]:
    """Local IPv4 addresses of the UDP sockets process `pid` holds (/proc, not the code)."""
    return {socket.inet_ntoa(bytes.fromhex(local.split(':')[0])[::-1])
            for _, local, _ in sockets_of([pid], ('udp',))}


def test_a_node_process_listens_on_loopback_only_whatever_the_environment(tmp_path):
    env = dict(os.environ, **dict(NETWORK_ENV, ROS_DOMAIN_ID=os.environ['ROS_DOMAIN_ID']))
    env.pop(OPT_IN_VAR, None)
    # the trajectory node: run_node makes it host-local before rclpy.init
    proc = subprocess.Popen([sys.executable, '-m', 'exo_teleop.nodes.trajectory'], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        addresses = set()
        end = time.monotonic() + 20.0
        while time.monotonic() < end and len(addresses) < 1:
            time.sleep(0.5)
            addresses = udp_local_addresses(proc.pid)
        time.sleep(1.0)
        addresses = udp_local_addresses(proc.pid)
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    assert addresses == {'127.0.0.1'}, addresses


def test_link_datagrams_by_hand():
    wrench = link_datagrams.FOLLOWER_WRENCH
    assert link_datagrams.encode(wrench, b'\x00\x01') == b'EXL1\x03\x00\x01'
    assert link_datagrams.decode(b'EXL1\x01abc') == (link_datagrams.LEADER_JOINTS, b'abc')
    for bad in (b'', b'EXL1', b'XXXX\x01abc', b'EXL1\x09abc'):
        with pytest.raises(link_datagrams.LinkError):
            link_datagrams.decode(bad)


def test_a_link_end_drops_malformed_and_foreign_datagrams():
    bridge = link_datagrams.LinkEnd()
    link = link_datagrams.LinkEnd(peer_port=bridge.port)
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        link.send(link_datagrams.HELLO, b'')  # names the link as the bridge's peer
        link.send(link_datagrams.FOLLOWER_WRENCH, b'cdr')
        stranger.sendto(b'EXL1\x03forged', ('127.0.0.1', bridge.port))
        stranger.sendto(b'garbage', ('127.0.0.1', bridge.port))
        time.sleep(0.05)
        assert bridge.drain(0.0) == [(link_datagrams.FOLLOWER_WRENCH, b'cdr')]
        assert bridge.counts['foreign'] == 1 and bridge.counts['malformed'] == 1
        time.sleep(0.05)
        assert link.drain(0.0) == []  # the bridge answered the hello
        assert link.counts['received'] == 1
    finally:
        stranger.close()
        bridge.close()
        link.close()
