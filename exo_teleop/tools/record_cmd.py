"""`exo-teleop record`: run the recorder node until Ctrl-C, SIGTERM or --duration."""

import time

from .signals import stop_requested


def add_parser(sub, name: str) -> None:
    """Register the subcommand."""
    p = sub.add_parser(name, help='record topics to an MCAP bag (rosbag2 layout)')
    p.add_argument('--output', '-o', required=True, help='bag directory (new or empty)')
    p.add_argument('--topics', nargs='*', default=[],
                   help='topics (default: every /exo /teleop /mock /diagnostics topic)')
    p.add_argument('--compression', choices=('zstd', 'lz4', 'none'), default='zstd')
    p.add_argument('--duration', type=float, default=0.0,
                   help='stop S seconds after the first topic was subscribed')
    p.add_argument('--max-size', type=int, default=0, help='split files above N bytes')
    p.add_argument('--max-file-duration', type=float, default=0.0,
                   help='split files every S seconds')
    p.set_defaults(run=run)


def run(args) -> int:
    """Record until interrupted."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from ..nodes.common import ParameterError, start_host_local
    from ..nodes.recorder import Recorder
    if start_host_local('record') is None:
        return 2
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = stop_requested()
    try:
        node = Recorder(parameter_overrides=[
            Parameter('output', value=args.output),
            Parameter('topics', value=list(args.topics) or ['']),
            Parameter('compression', value=args.compression),
            Parameter('max_bag_size_bytes', value=args.max_size),
            Parameter('max_bag_duration_s', value=float(args.max_file_duration))])
    except ParameterError as err:
        rclpy.shutdown()
        raise ValueError(str(err)) from None
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    end = float('inf')  # set when the first topic is subscribed (discovery takes ~1 s)
    started = time.monotonic()
    try:
        while not stop and time.monotonic() < end and node.bag is not None:
            executor.spin_once(timeout_sec=0.05)
            if args.duration > 0 and end == float('inf'):
                if node.received:
                    end = time.monotonic() + args.duration
                elif time.monotonic() - started > args.duration:
                    break  # nothing to record appeared at all
    finally:
        node.close()
        total = sum(node.received.values())
        executor.remove_node(node)
        node.destroy_node()
        rclpy.shutdown()
    print(f'{total} messages on {len(node.received)} topics -> {args.output}')
    return 0
