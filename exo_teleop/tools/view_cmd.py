"""`exo-teleop view [BAG]`: the session in the browser (Rerun): the exoskeleton posed by its
joint states, the human arm, the cuff forces, and the time series of view/logger.py.

Live, it subscribes over DDS like any outside client (raw: each topic is decimated to --hz
before a message is deserialized, and the drops are counted and shown), by default to
the topics the panels and the 3-D scene show (view/logger.py shown_topics), with the series
the panels plot (each series costs the SDK a call per flush:
every series of every topic was two thirds of the view's own CPU); `--topics` names others,
with every series of them. With a BAG it feeds the bag's messages through the same logger,
every series of every topic. The viewer is the Rerun CLI's web viewer,
listening on 127.0.0.1 only (`rerun --serve-web --bind 127.0.0.1`; the SDK's own serve
functions listen on every interface); `--save FILE.rrd` also writes what the viewer receives.
"""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import quote

from .signals import stop_requested

# the topics of a session and their types (live: what is subscribed; --topics narrows it)
TOPICS = {
    '/exo/joint_states': 'sensor_msgs/msg/JointState',
    '/exo/command': 'sensor_msgs/msg/JointState',
    '/exo/reference': 'sensor_msgs/msg/JointState',
    '/exo/ft/elbow': 'geometry_msgs/msg/WrenchStamped',
    '/exo/ft/hand': 'geometry_msgs/msg/WrenchStamped',
    '/exo/observer/disturbance': 'sensor_msgs/msg/JointState',
    '/exo/observer/friction': 'sensor_msgs/msg/JointState',
    '/exo/external_torque': 'sensor_msgs/msg/JointState',
    '/exo/controller/rbf': 'sensor_msgs/msg/JointState',
    '/teleop/leader/joint_states': 'sensor_msgs/msg/JointState',
    '/teleop/leader/pose': 'geometry_msgs/msg/PoseStamped',
    '/teleop/feedback_torque': 'sensor_msgs/msg/JointState',
    '/teleop/follower/wrench': 'geometry_msgs/msg/WrenchStamped',
    '/teleop/passivity': 'std_msgs/msg/Float64MultiArray',
    '/mock/truth/joint_states': 'sensor_msgs/msg/JointState',
    '/mock/truth/arm_joint_states': 'sensor_msgs/msg/JointState',
    '/mock/truth/friction': 'sensor_msgs/msg/JointState',
    '/mock/truth/external_torque': 'sensor_msgs/msg/JointState',
    '/mock/truth/wrench/elbow': 'geometry_msgs/msg/WrenchStamped',
    '/mock/truth/wrench/hand': 'geometry_msgs/msg/WrenchStamped',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}
# the default decimation: live, what a screen shows and a loaded host can draw (the view's
# own CPU is about proportional to it); a bag is logged once, as columns
LIVE_HZ, BAG_HZ = 30.0, 100.0
SERVER_START_S = 30.0  # the viewer binary's start-up on a loaded 2-core host
STATUS_EVERY_S = 5.0
FLUSH_EVERY_S = 1.0  # live: the plots' values go to the viewer in columns this often


def add_parser(sub, name: str) -> None:
    """Register the subcommand."""
    p = sub.add_parser(name, help='live 3-D view and plots of a session (or a bag) in the '
                                  'browser (Rerun, on 127.0.0.1)')
    p.add_argument('bag', nargs='?', help='bag directory or .mcap file (default: live)')
    p.add_argument('--topics', nargs='*', default=[], help='only these topics')
    p.add_argument('--hz', type=float, default=None,
                   help='at most this many messages per second per topic (0 = every one; '
                        f'default {LIVE_HZ:g} live, {BAG_HZ:g} for a bag)')
    p.add_argument('--port', type=int, default=9876, help="the viewer's gRPC port (127.0.0.1)")
    p.add_argument('--web-port', type=int, default=9090, help='the web viewer (127.0.0.1)')
    p.add_argument('--save', help='also write what the viewer receives to this .rrd file')
    p.add_argument('--no-serve', action='store_true',
                   help='no viewer server (with --save: write the file only)')
    p.add_argument('--duration', type=float, default=0.0,
                   help='stop after S seconds (0: at Ctrl-C; a bag without a viewer: at its end)')
    p.set_defaults(run=run)


def check_args(args) -> None:
    """Bad input as one ValueError naming the option (exit 2), before anything starts."""
    from ..view.scene import Decimator
    if args.hz is None:
        args.hz = BAG_HZ if args.bag else LIVE_HZ
    Decimator(args.hz)
    for option in ('port', 'web_port'):
        port = getattr(args, option)
        if not 1 <= port <= 65535 or (option == 'web_port' and port == args.port):
            raise ValueError(f'--{option.replace("_", "-")}: must be a free port 1..65535 '
                             f'other than the other one, got {port}')
    if args.no_serve and not args.save:
        raise ValueError('--no-serve: needs --save (else nothing would see the data)')
    if args.duration < 0:
        raise ValueError(f'--duration: must be >= 0, got {args.duration}')
    unknown = [t for t in args.topics if t not in TOPICS]
    if unknown and not args.bag:
        raise ValueError(f'--topics: not a session topic: {", ".join(unknown)} (known: '
                         f'{", ".join(TOPICS)})')
    if args.bag and not Path(args.bag).exists():
        raise ValueError(f'{args.bag}: no such bag')


def viewer_url(grpc_port: int, web_port: int) -> tuple[str, str]:
    """(the SDK's gRPC url, the browser's url) on 127.0.0.1."""
    grpc = f'rerun+http://127.0.0.1:{grpc_port}/proxy'
    return grpc, f'http://127.0.0.1:{web_port}/?url={quote(grpc, safe="")}'


def start_server(grpc_port: int, web_port: int) -> subprocess.Popen:
    """The Rerun CLI's web viewer + gRPC proxy on 127.0.0.1; returns once both listen."""
    from ..nodes.common import die_with_parent
    from .ports import port_holder, taken
    for port in (grpc_port, web_port):
        if taken('tcp', port):
            holder = port_holder('tcp', port)
            who = f'pid {holder[0]} ({holder[1]})' if holder else 'another process'
            raise ValueError(f'--port / --web-port: 127.0.0.1:{port} is taken by {who}')
    import rerun_cli  # the wheel's viewer binary, run directly (its `rerun` entry point
    rerun = Path(rerun_cli.__file__).with_name('rerun')  # would leave it behind as a grandchild)
    proc = subprocess.Popen(  # noqa: PLW1509 - preexec_fn only sets the death signal
        [str(rerun), '--serve-web', '--bind', '127.0.0.1', '--port', str(grpc_port),
         '--web-viewer-port', str(web_port), '--expect-data-soon'],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        preexec_fn=die_with_parent(os.getpid()))
    deadline = time.monotonic() + SERVER_START_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f'rerun exited with {proc.returncode}: '
                               f'{proc.stderr.read().strip()[-500:]}')
        if all(_listening(port) for port in (grpc_port, web_port)):
            return proc
        time.sleep(0.1)
    proc.terminate()
    raise RuntimeError(f'rerun did not listen on 127.0.0.1:{grpc_port} and :{web_port} '
                       f'within {SERVER_START_S:g} s')


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(('127.0.0.1', port)) == 0


def open_recording(args):
    """The Rerun stream with its sinks (viewer and/or file) and the layout."""
    import rerun as rr

    from ..view.logger import blueprint
    rec = rr.RecordingStream('exo_teleop_view')
    sinks = []
    if not args.no_serve:
        sinks.append(rr.GrpcSink(viewer_url(args.port, args.web_port)[0]))
    if args.save:
        Path(args.save).parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(args.save))
    rec.set_sinks(*sinks, default_blueprint=blueprint())
    return rec


def stamp_s(msg, fallback_s: float) -> float:
    """The header stamp [s since the epoch], or fallback_s for a message without one."""
    header = getattr(msg, 'header', None)
    if header is None or (header.stamp.sec == 0 and header.stamp.nanosec == 0):
        return fallback_s
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


def feed(logger, topic: str, type_name: str, msg, receipt_s: float) -> bool:
    """Hand one ROS message to the logger as plain data; False for a type it does not show."""
    t = stamp_s(msg, receipt_s)
    if type_name == 'sensor_msgs/msg/JointState':
        logger.joint_state(topic, t, list(msg.name), list(msg.position), list(msg.velocity),
                           list(msg.effort))
    elif type_name == 'geometry_msgs/msg/WrenchStamped':
        f, m = msg.wrench.force, msg.wrench.torque
        logger.wrench(topic, t, msg.header.frame_id, (f.x, f.y, f.z), (m.x, m.y, m.z))
    elif type_name == 'geometry_msgs/msg/PoseStamped':
        p = msg.pose.position
        logger.pose(topic, t, (p.x, p.y, p.z))
    elif type_name == 'std_msgs/msg/Float64MultiArray':
        logger.array(topic, t, list(msg.data))
    elif type_name == 'diagnostic_msgs/msg/DiagnosticArray':
        logger.diagnostics(topic, t, [
            (st.name, st.level[0] if isinstance(st.level, bytes) else int(st.level),
             st.message, {v.key: v.value for v in st.values}) for st in msg.status])
    else:
        return False
    return True


def run(args) -> int:
    check_args(args)
    server = None
    if not args.no_serve:
        server = start_server(args.port, args.web_port)
        sys.stdout.write(f'view: open {viewer_url(args.port, args.web_port)[1]}\n')
        sys.stdout.flush()
    try:
        rec = open_recording(args)
        if args.bag:
            return view_bag(args, rec, keep_serving=server is not None)
        return view_live(args, rec)
    finally:
        if server is not None:
            server.send_signal(signal.SIGTERM)
            try:
                server.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                server.kill()


def view_bag(args, rec, keep_serving: bool) -> int:
    """Every (decimated) message of the bag through the logger, in receive-time order."""
    from rclpy.serialization import deserialize_message

    from ..bag.reader import BagError, read_messages
    from ..nodes.recorder import message_class
    from ..view.logger import SessionLogger
    from ..view.scene import Decimator
    try:
        messages = read_messages(args.bag, args.topics or None)
    except BagError as err:
        raise ValueError(str(err)) from None
    logger, decimator = SessionLogger(rec), Decimator(args.hz)
    skipped = set()
    # Ctrl-C's handler before the line that says the bag is shown: a SIGINT sent on reading
    # it must not fall into the gap before wait() (a process started with SIGINT ignored
    # would then serve until --duration)
    stop = stop_requested() if keep_serving else None
    for m in messages:
        if stop:
            break
        receipt_s = m.log_time_ns * 1e-9
        if not decimator.keep(m.topic, receipt_s):
            continue
        try:
            msg = deserialize_message(m.data, message_class(m.type))
        except (ImportError, AttributeError, ValueError):
            skipped.add(m.topic)
            continue
        if not feed(logger, m.topic, m.type, msg, receipt_s):
            skipped.add(m.topic)
    logger.flush()
    rec.flush()
    sys.stdout.write(f'view: {len(messages)} messages of {args.bag}\n{decimator.summary()}\n')
    if skipped:
        sys.stdout.write(f'view: not shown (types without a view): {", ".join(sorted(skipped))}\n')
    if keep_serving:
        wait(args.duration, stop)
    rec.disconnect()
    return 0


def wait(duration_s: float, stop: list | None = None) -> None:
    """Until Ctrl-C / SIGINT / SIGTERM (the handlers of `stop`, installed now if None), or
    duration_s (> 0)."""
    end = time.monotonic() + duration_s if duration_s > 0 else float('inf')
    stop = stop_requested() if stop is None else stop
    try:
        while not stop and time.monotonic() < end:
            time.sleep(0.1)
    except KeyboardInterrupt:
        pass


def view_live(args, rec) -> int:
    """Subscribe the session's topics over DDS until Ctrl-C / SIGTERM / --duration (the
    executor and the logger in this one thread)."""
    import rclpy
    from rclpy.serialization import deserialize_message

    from ..nodes.common import make_executor, spin_once, start_host_local
    from ..nodes.recorder import message_class
    from ..view.logger import PANEL_SERIES, SessionLogger, shown_topics
    from ..view.scene import Decimator
    if start_host_local('view') is None:
        return 2
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node('exo_teleop_view')
    # by default what the panels and the 3-D scene show (--topics: every series of those)
    logger = SessionLogger(rec, series=None if args.topics else PANEL_SERIES)
    decimator = Decimator(args.hz)
    unreadable: dict[str, int] = {}  # topic -> messages that could not be shown

    def subscribe(topic: str, type_name: str) -> None:
        cls = message_class(type_name)

        def on_bytes(data: bytes) -> None:
            now = time.time()
            if not decimator.keep(topic, time.monotonic()):
                return  # dropped before deserializing
            try:
                feed(logger, topic, type_name, deserialize_message(data, cls), now)
            except (TypeError, ValueError, RuntimeError):  # a message it cannot read
                unreadable[topic] = unreadable.get(topic, 0) + 1
        node.create_subscription(cls, topic, on_bytes, 10, raw=True)

    topics = args.topics or shown_topics()
    for topic in topics:
        subscribe(topic, TOPICS[topic])
    sys.stdout.write(f'view: live, {len(topics)} topics on ROS_DOMAIN_ID '
                     f'{os.environ.get("ROS_DOMAIN_ID", "0")}\n')
    sys.stdout.flush()
    executor = make_executor('events')
    executor.add_node(node)
    # Ctrl-C / SIGTERM end the loop between callbacks (a KeyboardInterrupt inside
    # deserialize_message surfaced as a TypeError and ended the view with code 1)
    stop = stop_requested()
    end = time.monotonic() + args.duration if args.duration > 0 else float('inf')
    next_status = time.monotonic() + STATUS_EVERY_S
    next_flush = time.monotonic() + FLUSH_EVERY_S
    try:
        while not stop and time.monotonic() < end and spin_once(executor, 0.05):
            if time.monotonic() >= next_flush:
                next_flush = time.monotonic() + FLUSH_EVERY_S
                logger.flush()
            if time.monotonic() >= next_status:
                next_status += STATUS_EVERY_S
                show_drops(rec, decimator, args.hz)
    except KeyboardInterrupt:
        pass
    finally:
        logger.flush()
        show_drops(rec, decimator, args.hz)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
        rec.flush()
        rec.disconnect()
    sys.stdout.write(f'view: {sum(logger.logged.values())} messages shown\n'
                     f'{decimator.summary()}\n')
    if unreadable:
        sys.stdout.write(f'view: not readable (dropped): {unreadable}\n')
    return 0


def show_drops(rec, decimator, hz: float) -> None:
    """What the decimation dropped so far, as a text entry of the view."""
    import rerun as rr
    if decimator.dropped:
        rec.log('view', rr.TextLog(f'decimated to {hz:g} Hz per topic:\n'
                                   f'{decimator.summary()}', level='INFO'))
