"""Where a process's DDS participant may be reached: this host only, or the network.

The exoskeleton's own graph (device and control nodes, recorder, bringup, player) is
**host-local by construction**: `apply_host_local()`, called before `rclpy.init`, gives the
process a Fast DDS profile whose only transport is UDPv4 bound to 127.0.0.1 (no shared memory,
see host_local_profile), with discovery by unicast to 127.0.0.1 (no multicast), and sets
ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT so that rmw_fastrtps keeps that profile. It does
this whatever ROS_AUTOMATIC_DISCOVERY_RANGE, ROS_STATIC_PEERS or FASTDDS_BUILTIN_TRANSPORTS
say: those variables alone never put the motors on a network. (rmw_fastrtps's own LOCALHOST
range is not enough: it adds a UDP transport that listens on 0.0.0.0.)
ROS_DOMAIN_ID is kept; on loopback it only separates sessions of this host.

Opting out is explicit: EXO_TELEOP_GRAPH_ON_NETWORK=1 (set by `exo-teleop bringup
--graph-on-network`) leaves the ROS variables as they are, with a warning: every host that
reaches the graph can then publish /exo/command and call the driver's services.

Only the teleop link (`teleop_link`, started by teleop_bridge) holds a participant for the
network, in a process of its own: Fast DDS reads one profile per process. `remote_env()`
builds its environment from the bridge's parameters.
"""

import hashlib
import ipaddress
import os
import sys
import tempfile
from pathlib import Path

OPT_IN_VAR = 'EXO_TELEOP_GRAPH_ON_NETWORK'
PROFILE_VAR = 'FASTRTPS_DEFAULT_PROFILES_FILE'
# variables that would widen a participant's reach; the host-local profile replaces them
NETWORK_VARS = ('ROS_STATIC_PEERS', 'FASTDDS_BUILTIN_TRANSPORTS', 'ROS_LOCALHOST_ONLY',
                'ROS_DISCOVERY_SERVER', 'FASTDDS_DEFAULT_PROFILES_FILE')
MAX_PARTICIPANTS_PER_HOST = 32  # unicast discovery probes this many participant ports

_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<!-- exo_teleop: {what} (written by exo_teleop/nodes/dds_scope.py) -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>exo_udp</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>{whitelist}</interfaceWhiteList>
      <maxInitialPeersRange>{peers_range}</maxInitialPeersRange>
    </transport_descriptor>{shm_descriptor}
  </transport_descriptors>
  <participant profile_name="exo_teleop" is_default_profile="true">
    <rtps>{builtin}
      <userTransports>
        <transport_id>exo_udp</transport_id>{shm_use}
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
"""
_LOOPBACK_BUILTIN = """
      <builtin>
        <metatrafficUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>"""


def _address(addr: str) -> str:
    return f'<address>{addr}</address>'


def host_local_profile() -> str:
    """The Fast DDS XML of the exoskeleton's graph: UDPv4 on 127.0.0.1 only. No shared
    memory: a writer to the shared-memory port of a peer killed with SIGKILL can block until
    Fast DDS's health check gives up on it (healthy_check_timeout_ms, 1 s by default), and
    rclpy publishes holding the GIL, so a killed controller could stall the real-time loop
    for a second (the faults issue's one-second stalls); a UDP send never waits for its
    receiver."""
    return _PROFILE.format(what='host-local participant: UDPv4 on 127.0.0.1 only',
                           whitelist=_address('127.0.0.1'),
                           peers_range=MAX_PARTICIPANTS_PER_HOST,
                           shm_descriptor='', builtin=_LOOPBACK_BUILTIN, shm_use='')


def interface_profile(interface: str) -> str:
    """Fast DDS XML of a network participant that uses one interface (UDPv4 only)."""
    return _PROFILE.format(what=f'network participant on {interface} only',
                           whitelist=_address(interface), peers_range=4, shm_descriptor='',
                           builtin='', shm_use='')


def write_profile(text: str) -> Path:
    """The profile as a file (named by its content, so concurrent writers agree)."""
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    path = Path(tempfile.gettempdir()) / f'exo_teleop_fastdds_{os.getuid()}_{digest}.xml'
    if not path.exists() or path.read_text() != text:
        tmp = path.with_suffix(f'.{os.getpid()}.tmp')
        tmp.write_text(text)
        os.replace(tmp, path)
    return path


def graph_on_network(env=os.environ) -> bool:
    """Whether the user opted the exoskeleton's graph onto the network."""
    return env.get(OPT_IN_VAR, '') not in ('', '0')


def host_local_env(env) -> str:
    """Make `env` (a mutable mapping) host-local unless opted out; returns what it uses."""
    domain = env.get('ROS_DOMAIN_ID', '0')
    if graph_on_network(env):
        range_ = env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET (ROS default)')
        return (f'DDS: ON THE NETWORK ({OPT_IN_VAR}=1; discovery {range_}, domain {domain}): '
                'any host that reaches it can command the motors')
    for name in NETWORK_VARS:
        env.pop(name, None)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    env[PROFILE_VAR] = str(write_profile(host_local_profile()))
    env.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    if env['RMW_IMPLEMENTATION'] != 'rmw_fastrtps_cpp':
        raise RuntimeError(f'RMW_IMPLEMENTATION={env["RMW_IMPLEMENTATION"]}: the host-local '
                           'graph needs rmw_fastrtps_cpp (the only RMW of the PyPI wheels)')
    return f'DDS: host-local (UDP on 127.0.0.1 only), domain {domain}'


def apply_host_local() -> str:
    """host_local_env on this process's environment; call before rclpy.init."""
    return host_local_env(os.environ)


def start_host_local(who: str):
    """apply_host_local for process `who`: its one-line summary, or None (and the reason on
    stderr) when it cannot be host-local. An opted-out graph is warned about."""
    try:
        summary = apply_host_local()
    except RuntimeError as err:
        sys.stderr.write(f'{who}: error: {err}\n')
        return None
    if graph_on_network():
        sys.stderr.write(f'{who}: WARNING: {summary}\n')
    return summary


DISCOVERY_RANGES = ('SUBNET', 'LOCALHOST')


def check_remote(domain_id: int, discovery_range: str, static_peers: str,
                 interface: str) -> list[str]:
    """Validate the teleop link's network settings; raise ValueError naming the field."""
    if not 0 <= domain_id <= 232:
        raise ValueError(f'remote_domain_id: must be 0..232, got {domain_id}')
    if discovery_range not in DISCOVERY_RANGES:
        raise ValueError(f'remote_discovery_range: must be one of {DISCOVERY_RANGES}, '
                         f'got {discovery_range!r}')
    peers = [p.strip() for p in static_peers.split(';') if p.strip()]
    for field, values in (('remote_static_peers', peers),
                          ('remote_interface', [interface] if interface else [])):
        for value in values:
            try:
                ipaddress.IPv4Address(value)
            except ValueError:
                raise ValueError(f'{field}: {value!r} is not an IPv4 address') from None
    return peers


def remote_env(base, domain_id: int, discovery_range: str, static_peers: str,
               interface: str) -> dict:
    """The environment of the teleop link's network participant (from the bridge's
    parameters, never from the variables the graph inherited). UDPv4 only: the remote is
    another host. LOCALHOST (a follower simulated on this host, on its own domain) uses the
    host-local profile."""
    peers = check_remote(domain_id, discovery_range, static_peers, interface)
    env = {k: v for k, v in base.items()
           if k not in NETWORK_VARS + (PROFILE_VAR, OPT_IN_VAR, 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    env['ROS_DOMAIN_ID'] = str(domain_id)
    if discovery_range == 'LOCALHOST':
        host_local_env(env)
        return env
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    if peers:
        env['ROS_STATIC_PEERS'] = ';'.join(peers)
    if interface:
        env[PROFILE_VAR] = str(write_profile(interface_profile(interface)))
    else:
        env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
    return env
