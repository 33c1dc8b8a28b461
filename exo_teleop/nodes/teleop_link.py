"""`teleop_link`: the only participant of the exoskeleton that is on the network.

teleop_bridge starts it as a child process (`LinkEnd.spawn`), with an environment built from
the bridge's `remote_*` parameters (nodes/dds_scope.remote_env), never from the variables the
graph inherited. It carries exactly three topics, as serialized CDR bytes it never decodes:
- /teleop/leader/joint_states and /teleop/leader/pose: received from the bridge over
  127.0.0.1, published to the remote side;
- /teleop/follower/wrench: subscribed on the remote side (best effort, matches both kinds of
  publisher), sent to the bridge over 127.0.0.1. The bridge validates it.
The node has no parameter services, no /rosout, no /parameter_events and no type-description
service, so the remote side sees those three topics and reaches no service or parameter. It
exits when the bridge dies (PR_SET_PDEATHSIG) or stops answering.

Datagrams between bridge and link: nodes/link_datagrams.py.

`--transport zenoh` runs the link on Zenoh instead (nodes/teleop_link_zenoh.py): the bridge's
end as here (`--side leader --bridge-port P`), or the robot's end (`--side follower`), which
bridges the robot's host-local ROS graph.
"""

import argparse
import sys
import threading
import time

from .link_datagrams import (
    BRIDGE_SILENT_EXIT_S,
    FOLLOWER_WRENCH,
    HELLO,
    HELLO_EVERY_S,
    LEADER_JOINTS,
    LEADER_POSE,
    LINK_EXECUTOR,
    MAX_DATAGRAM,
    TOPICS,
    LinkEnd,
)


# -- the link process ------------------------------------------------------------------------
def _relay_to_remote(end: LinkEnd, publishers: dict, stop: threading.Event) -> None:
    """Bridge -> remote: publish what the bridge sends; exit when it has gone silent."""
    end.sock.settimeout(HELLO_EVERY_S)
    hello_s = -float('inf')
    while not stop.is_set():
        if time.monotonic() - hello_s >= HELLO_EVERY_S:
            end.send(HELLO, b'')
            hello_s = time.monotonic()
        try:
            datagram, addr = end.sock.recvfrom(MAX_DATAGRAM)
        except TimeoutError:
            datagram = None
        now = time.monotonic()
        if datagram is not None:
            item = end.accept(datagram, addr, now)
            if item is not None and item[0] in publishers:
                publishers[item[0]].publish(item[1])  # serialized bytes, as received
        if now - end.last_heard_s > BRIDGE_SILENT_EXIT_S:
            stop.set()


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog='teleop_link', description=__doc__.split('\n')[0])
    p.add_argument('--bridge-port', type=int,
                   help='the bridge\'s datagram port on 127.0.0.1 (the leader\'s end)')
    p.add_argument('--transport', choices=('dds', 'zenoh'), default='dds')
    p.add_argument('--side', choices=('leader', 'follower'), default='leader')
    p.add_argument('--zenoh-config', help='Zenoh JSON5 configuration (transport zenoh)')
    p.add_argument('--name', default='', help='this end\'s certificate common name '
                   '(default: the side)')
    p.add_argument('--peer-name', default='', help='the common name expected of the other '
                   'end (default: the other side)')
    p.add_argument('--require-signature', type=_bool, default=True,
                   help='refuse unsigned samples (true; false: the router ACL is the only guard)')
    p.add_argument('--max-age-s', type=float, default=1.0,
                   help='refuse samples stamped further from this host\'s clock [s]')
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    if args.transport == 'dds' and (args.bridge_port is None or args.side != 'leader'):
        p.error('transport dds: the leader\'s end only, with --bridge-port')
    if args.transport == 'zenoh' and not args.zenoh_config:
        p.error('transport zenoh needs --zenoh-config')
    if args.side == 'leader' and args.bridge_port is None:
        p.error('the leader\'s end needs --bridge-port (teleop_bridge starts it)')
    return args


def _bool(text: str) -> bool:
    if text.lower() in ('1', 'true', 'yes', 'on'):
        return True
    if text.lower() in ('0', 'false', 'no', 'off'):
        return False
    raise argparse.ArgumentTypeError(f'not a boolean: {text!r}')


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.transport == 'zenoh':
        from . import teleop_link_zenoh
        return (teleop_link_zenoh.run_leader if args.side == 'leader' else
                teleop_link_zenoh.run_follower)(args)
    return run_dds(args)


def run_dds(args) -> int:
    import rclpy
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from rclpy.executors import ExternalShutdownException
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from .common import make_executor, spin_once

    end = LinkEnd(peer_port=args.bridge_port)
    end.last_heard_s = time.monotonic()
    rclpy.init(args=['teleop_link'])
    node = rclpy.create_node(
        'teleop_link', start_parameter_services=False, enable_rosout=False,
        parameter_overrides=[Parameter('start_type_description_service', value=False)])
    # rclpy always creates /parameter_events; this node never changes a parameter, so the
    # remote side is left with the three /teleop topics alone
    node.destroy_publisher(node._parameter_event_publisher)
    publishers = {LEADER_JOINTS: node.create_publisher(JointState, TOPICS[LEADER_JOINTS], 10),
                  LEADER_POSE: node.create_publisher(PoseStamped, TOPICS[LEADER_POSE], 10)}
    node.create_subscription(WrenchStamped, TOPICS[FOLLOWER_WRENCH],
                             lambda raw: end.send(FOLLOWER_WRENCH, raw),
                             qos_profile_sensor_data, raw=True)
    stop = threading.Event()
    relay = threading.Thread(target=_relay_to_remote, args=(end, publishers, stop),
                             daemon=True)
    relay.start()
    executor = make_executor(LINK_EXECUTOR)
    executor.add_node(node)
    try:
        while not stop.is_set() and spin_once(executor, 0.2):
            pass
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        stop.set()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
