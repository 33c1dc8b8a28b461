"""teleop_bridge's remote side: the link process it starts, and what the bridge knows of it.

`remote` (read-only parameter of the bridge):
- `link` (default): today's DDS link on a LAN (nodes/teleop_link.py), configured by
  remote_domain_id, remote_discovery_range, remote_static_peers and remote_interface.
- `zenoh`: the link on Zenoh (nodes/teleop_link_zenoh.py), configured by the Zenoh JSON5
  file `zenoh_config`, with mutual TLS, role certificates and signed samples; it reports
  its state (peer, round trip, refusals by reason, certificate days) in STATUS datagrams.
- `graph`: the follower is a node of this host's graph (tests in one process).
Either link process runs SCHED_FIFO `link_priority` (it relays the haptic feedback).
"""

import json
import math
import os

from ..realtime import fifo_preexec, scheduling_of
from . import link_datagrams
from .common import ParameterError, declare, die_with_parent
from .dds_scope import remote_env

REMOTES = ('link', 'zenoh', 'graph')
LINK_PRIORITY = 30  # SCHED_FIFO of the link process: below the loop (50) and the mock (40)
LINK_SILENT_S = 2.0  # no hello from the link process this long: it is reported gone


def declare_remote(node) -> tuple[str, dict]:
    """`remote` and every parameter of both link kinds, whichever is chosen (the interface
    reference, --set and ctl see the same names in every mode): (remote, settings)."""
    remote = declare(node, 'remote', 'link', f'remote side: {" | ".join(REMOTES)}',
                     read_only=True)
    if remote not in REMOTES:
        raise ParameterError(f'remote: must be one of {REMOTES}, got {remote!r}')
    settings = {'dds': _dds_settings(node), 'zenoh': _zenoh_settings(node),
                'link_priority': declare(
                    node, 'link_priority', LINK_PRIORITY,
                    'SCHED_FIFO of the link process, which relays the haptic feedback '
                    '(below the loop and the emulated devices; 0 = normal)',
                    read_only=True, min_value=0, max_value=98)}
    return remote, settings


def _dds_settings(node) -> list:
    return [
        declare(node, 'remote_domain_id', 0, 'ROS domain of the remote robot (remote: link)',
                read_only=True, min_value=0, max_value=232),
        declare(node, 'remote_discovery_range', 'SUBNET',
                'SUBNET (another host) | LOCALHOST (a follower simulated here) (remote: link)',
                read_only=True),
        declare(node, 'remote_static_peers', '',
                'remote hosts to discover by unicast, ";"-separated IPv4 (remote: link)',
                read_only=True),
        declare(node, 'remote_interface', '',
                'IPv4 address of the interface the link uses ("" = every one; remote: link)',
                read_only=True)]


def _zenoh_settings(node) -> dict:
    return {
        'config': declare(node, 'zenoh_config', '',
                          'Zenoh JSON5 file of the link (remote: zenoh): endpoints, TLS files',
                          read_only=True),
        'signed': declare(node, 'require_signature', True,
                          'refuse follower samples not signed by the follower\'s certificate '
                          '(false: a robot behind the standard zenoh-bridge-ros2dds; the '
                          'router ACL is then the only guard; remote: zenoh)', read_only=True),
        'name': declare(node, 'zenoh_name', 'leader',
                        'common name of this end\'s certificate (remote: zenoh)',
                        read_only=True),
        'peer': declare(node, 'zenoh_peer_name', 'follower',
                        'common name the follower\'s certificate must have (remote: zenoh)',
                        read_only=True)}


def _zenoh_args(node, z: dict) -> tuple[list[str], str]:
    if not z['config']:
        raise ParameterError('zenoh_config: remote zenoh needs a Zenoh configuration file')
    args = ['--transport', 'zenoh', '--side', 'leader', '--zenoh-config',
            os.path.abspath(z['config']), '--name', z['name'], '--peer-name', z['peer'],
            '--require-signature', str(z['signed']).lower()]
    summary = f"zenoh, {z['config']}, peer {z['peer']!r}, signatures " + \
        ('required' if z['signed'] else 'NOT required')
    if not z['signed']:
        node.get_logger().warn('require_signature: false: the follower\'s samples are not '
                               'checked; the router\'s access-control list is the only guard '
                               'against a forged wrench')
    return args, summary


class RemoteLink:
    """The bridge's end of the link process (datagrams on 127.0.0.1) and its state."""

    def __init__(self, node, remote: str, link: dict):
        self.node = node
        self.remote = remote
        if remote == 'zenoh':
            extra, summary = _zenoh_args(node, link['zenoh'])
            env = dict(os.environ)
        else:
            settings = link['dds']
            extra, summary = [], (f'remote domain {settings[0]}, discovery {settings[1]}, '
                                  f'peers {settings[2] or "-"}, interface '
                                  f'{settings[3] or "all"}')
            try:
                env = remote_env(os.environ, *settings)
            except ValueError as err:
                raise ParameterError(str(err)) from err
        priority = link['link_priority']
        self.end = link_datagrams.LinkEnd()
        self.end.spawn(env, preexec_fn=fifo_preexec(priority, die_with_parent(os.getpid())),
                       extra_args=tuple(extra))
        self.alive = True
        self.gone = 0
        self.status: dict = {}
        self._state = None
        scheduling = scheduling_of(self.end.child.pid)
        node.get_logger().info(f'teleop link (pid {self.end.child.pid}, {scheduling}): '
                               f'{summary}')
        if priority and scheduling == 'normal':
            node.get_logger().warn(f'link_priority {priority} refused (no right to SCHED_FIFO):'
                                   ' the link runs at normal scheduling and a loaded host '
                                   'can starve the feedback (link losses)')

    @property
    def child(self):
        """The link process (subprocess.Popen)."""
        return self.end.child

    @property
    def counts(self) -> dict:
        return self.end.counts

    def drain(self, now_s: float) -> list[bytes]:
        """The follower wrenches (CDR) the link delivered; STATUS datagrams are taken."""
        wrenches = []
        for tag, payload in self.end.drain(now_s):
            if tag == link_datagrams.FOLLOWER_WRENCH:
                wrenches.append(payload)
            elif tag == link_datagrams.STATUS:
                self._on_status(payload)
        return wrenches

    def _on_status(self, payload: bytes) -> None:
        try:
            status = json.loads(payload)
        except ValueError:
            self.end.counts['malformed'] += 1
            return
        if not isinstance(status, dict):
            self.end.counts['malformed'] += 1
            return
        self.status = status
        state = (status.get('state'), status.get('reason'))
        if state != self._state:
            log = self.node.get_logger()
            if status.get('state') == 'up':
                log.info(f'teleop link up: peer {status.get("peer") or "-"}')
            else:
                (log.error if status.get('fatal') else log.warn)(
                    f'teleop link down: {status.get("reason")}')
            self._state = state

    def watch(self, now_s: float) -> None:
        """Notice a link process that is gone (timer)."""
        end = self.end
        alive = end.child.poll() is None and now_s - end.last_heard_s <= LINK_SILENT_S
        if self.alive and not alive and end.last_heard_s > -math.inf:
            self.gone += 1
            self.node.get_logger().error(
                f'teleop link process gone (exit code {end.child.poll()}): no follower '
                'data; feedback fades to zero')
        self.alive = alive or end.last_heard_s == -math.inf

    def up(self) -> bool:
        """The process runs and (zenoh) reports the link up."""
        if not self.alive:
            return False
        return self.remote != 'zenoh' or self.status.get('state') == 'up'

    def diagnostics(self) -> dict:
        values = {f'link_{k}': v for k, v in self.end.counts.items()}
        values['link_gone'] = self.gone
        for key, value in self.status.items():
            if key != 'fatal':
                values[f'link_{key}'] = value
        if self.remote == 'zenoh' and not self.alive and 'link_state' in values:
            values['link_state'] = 'down'
        return values

    def send(self, tag: int, payload: bytes) -> None:
        self.end.send(tag, payload)

    def close(self) -> None:
        self.end.close()
