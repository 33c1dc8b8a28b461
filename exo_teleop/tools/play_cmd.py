"""`exo-teleop play BAG`: republish a bag with its original timing."""

import time

from ..bag.reader import BagError, read_messages
from .signals import stop_requested


def add_parser(sub, name: str) -> None:
    """Register the subcommand."""
    p = sub.add_parser(name, help='republish a recorded bag')
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    p.add_argument('--topics', nargs='*', default=[], help='only these topics')
    p.add_argument('--loop', action='store_true', help='start again at the end')
    p.set_defaults(run=run)


def schedule(log_times_ns: list[int], rate: float) -> list[float]:
    """Seconds after the start at which each message is due, for a speed factor `rate`."""
    t0 = log_times_ns[0]
    return [(t - t0) * 1e-9 / rate for t in log_times_ns]


def run(args) -> int:
    """Publish every message when it is due (serialized bytes, no re-encoding)."""
    if not args.rate > 0:
        raise ValueError(f'--rate: must be > 0, got {args.rate}')
    try:
        messages = read_messages(args.bag, args.topics or None)
    except BagError as err:
        raise ValueError(str(err)) from None
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from ..nodes.common import start_host_local
    from ..nodes.recorder import message_class
    if start_host_local('play') is None:
        return 2
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = stop_requested()
    node = rclpy.create_node('player')
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    publishers = {}
    for m in messages:
        if m.topic not in publishers:
            publishers[m.topic] = node.create_publisher(message_class(m.type), m.topic, qos)
    due = schedule([m.log_time_ns for m in messages], args.rate)
    published = 0
    try:
        # give subscribers up to 2 s to match the new publishers (DDS discovery)
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and not all(
                p.get_subscription_count() for p in publishers.values()):
            time.sleep(0.05)
        # matched on this side is not yet matched on the reader's (a loaded host: 0.2 s lost
        # the first messages once in CI)
        time.sleep(1.0)
        while not stop:
            start = time.monotonic()
            for m, t in zip(messages, due, strict=True):
                delay = start + t - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                if stop:
                    break
                publishers[m.topic].publish(m.data)
                published += 1
            if not args.loop:
                break
    finally:
        node.destroy_node()
        rclpy.shutdown()
    print(f'published {published} messages on {len(publishers)} topics')
    return 0
