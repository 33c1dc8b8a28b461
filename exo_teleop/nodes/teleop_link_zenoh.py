"""`teleop_link --transport zenoh`: the link process on Zenoh (link/zenoh_link.py).

- `--side leader --bridge-port P` (started by teleop_bridge with `remote: zenoh`): the
  bridge's datagrams on 127.0.0.1 (nodes/link_datagrams.py: the same tags) to and from Zenoh.
  No rclpy: nothing of the exoskeleton's graph is in this process. Twice a second it sends
  the bridge a STATUS datagram (JSON: link/zenoh_link.ZenohLink.status), which the bridge puts
  on /diagnostics.
- `--side follower` (on the robot's host, and what remote_sim starts): the robot's local ROS
  graph, host-local (nodes/dds_scope.py), to and from Zenoh: /teleop/leader/* published
  there, /teleop/follower/wrench taken from there. It logs the link's status every 10 s.

A configuration or certificate that cannot be used: one line naming the file and what is
wrong. Standalone, the process then exits 2; under the bridge it reports the link down with
that line (the bridge keeps the haptics running, without feedback) and exits 2.
"""

import json
import sys
import threading
import time

from ..link.certs import CertError
from ..link.zconfig import LinkConfigError, load_link
from ..link.zenoh_link import TOPICS, ZenohLink
from . import link_datagrams as dgram

STATUS_EVERY_S = 0.5
FOLLOWER_STATUS_LOG_S = 10.0


def link_settings(config_path: str, name: str, side: str, require_signature: bool, log):
    """(settings, None) or (None, the one-line error); warns through `log` about what
    weakens the link (plaintext allowed, signatures off)."""
    try:
        settings = load_link(config_path, name or side, side)
    except (LinkConfigError, CertError) as err:
        return None, str(err)
    if settings.insecure:
        log(f'WARN: {config_path}: metadata insecure: true: plaintext endpoints '
            'allowed; for tests only')
    if not require_signature:
        log('WARN: require_signature is off: unsigned samples are accepted and the router\'s '
            'access-control list is the only guard against a forged follower wrench')
    elif settings.key is None:
        return None, (f'{config_path}: require_signature needs this end\'s certificate '
                      'and key (transport/link/tls/connect_certificate, connect_private_key)')
    return settings, None


def _settings(args, log):
    return link_settings(args.zenoh_config, args.name, args.side, args.require_signature, log)


def _log(line: str) -> None:
    sys.stderr.write(f'teleop_link: {line}\n')
    sys.stderr.flush()


def run_leader(args) -> int:
    """Bridge datagrams <-> Zenoh, until the bridge goes silent."""
    end = dgram.LinkEnd(peer_port=args.bridge_port)
    end.last_heard_s = time.monotonic()
    settings, error = _settings(args, _log)
    if error is not None:
        _log(f'error: {error}')
        end.send(dgram.HELLO, b'')  # the bridge learns this end's address from its hello
        end.send(dgram.STATUS, json.dumps({'state': 'down', 'reason': error,
                                           'fatal': True}).encode())
        end.sock.close()
        return 2
    names = {dgram.TOPICS[tag]: tag for tag in dgram.TOPICS}
    link = ZenohLink(settings, 'leader', args.peer_name or 'follower', args.require_signature,
                     lambda name, payload: end.send(names[name], payload),
                     max_age_s=args.max_age_s, log=_log)
    link.start()
    end.sock.settimeout(dgram.HELLO_EVERY_S / 2)
    hello_s = status_s = -float('inf')
    try:
        while True:
            now = time.monotonic()
            if now - hello_s >= dgram.HELLO_EVERY_S:
                end.send(dgram.HELLO, b'')
                hello_s = now
            if now - status_s >= STATUS_EVERY_S:
                end.send(dgram.STATUS, json.dumps(link.status()).encode())
                status_s = now
            try:
                datagram, addr = end.sock.recvfrom(dgram.MAX_DATAGRAM)
            except TimeoutError:
                datagram = None
            now = time.monotonic()
            if datagram is not None:
                item = end.accept(datagram, addr, now)
                if item is not None and dgram.TOPICS.get(item[0]) in link.keys_out:
                    link.send(dgram.TOPICS[item[0]], item[1])
            if now - end.last_heard_s > dgram.BRIDGE_SILENT_EXIT_S:
                return 0
    except KeyboardInterrupt:
        return 0
    finally:
        link.close()
        end.sock.close()


def run_follower(args) -> int:
    """The robot's local ROS graph <-> Zenoh."""
    settings, error = _settings(args, _log)
    if error is not None:
        _log(f'error: {error}')
        return 2
    from .common import start_host_local
    if start_host_local('teleop_link') is None:
        return 2
    import rclpy
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from rclpy.executors import ExternalShutdownException
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from .common import make_executor, spin_once

    rclpy.init(args=['teleop_link'])
    node = rclpy.create_node(
        'teleop_link', start_parameter_services=False, enable_rosout=False,
        parameter_overrides=[Parameter('start_type_description_service', value=False)])
    types = {'/teleop/leader/joint_states': JointState, '/teleop/leader/pose': PoseStamped}
    publishers = {name: node.create_publisher(types[name], name, 10)
                  for name in TOPICS['leader']}
    link = ZenohLink(settings, 'follower', args.peer_name or 'leader', args.require_signature,
                     lambda name, payload: publishers[name].publish(payload),
                     max_age_s=args.max_age_s, log=_log)
    node.create_subscription(WrenchStamped, '/teleop/follower/wrench',
                             lambda raw: link.send('/teleop/follower/wrench', raw),
                             qos_profile_sensor_data, raw=True)
    link.start()
    stop = threading.Event()

    def log_status():
        while not stop.wait(FOLLOWER_STATUS_LOG_S):
            _log(f'status {json.dumps(link.status())}')
    threading.Thread(target=log_status, daemon=True).start()
    executor = make_executor(dgram.LINK_EXECUTOR)
    executor.add_node(node)
    try:
        while spin_once(executor, 0.2):
            pass
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        stop.set()
        _log(f'status {json.dumps(link.status())}')
        link.close()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
