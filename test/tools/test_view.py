"""`exo-teleop view`: live against a 1 kHz mock session, and over the session's bag.

What the viewer received is read back from the .rrd it saved (Rerun's own reader) and
compared with the bag (the same messages, recorded by the session itself)."""

import os
import shutil
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from ros_helpers import descendants_of, free_port, sockets_of, wait_for

from exo_teleop.bag.reader import read_messages
from exo_teleop.core.model import ExoModel
from exo_teleop.core.tables import JOINT_NAMES
from exo_teleop.view.scene import Decimator, Skeleton, force_arrow, joint_vector

# the live session, the browser and bringup --view run in real time (`make test` runs
# them alone); bad input and the scene's geometry do not
REALTIME = pytest.mark.realtime

REPO = Path(__file__).resolve().parents[2]
EXO = [sys.executable, '-m', 'exo_teleop.tools.cli']
SESSION_S = 8.0


def rrd_chunks(path: Path) -> dict:
    """{entity path: [record batches]} of an .rrd (Rerun's reader)."""
    from rerun.chunk import RrdReader
    out = {}
    for chunk in RrdReader(str(path)).stream():
        out.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return out


def scalar_series(chunks: dict, entity: str) -> dict:
    """{ros_time ns: value} of one Scalars entity."""
    series = {}
    for batch in chunks.get(entity, []):
        names = batch.schema.names
        times = batch.column(names.index('ros_time')).cast('int64').to_pylist()
        values = batch.column(names.index('Scalars:scalars')).to_pylist()
        for t, v in zip(times, values, strict=True):
            if t is not None and v:
                series[t] = v[0]
    return series


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def listening_sockets(pids: list[int]) -> list[tuple[str, str]]:
    """(protocol, local address) of every socket the processes hold that listens or is bound
    (TCP in LISTEN, UDP bound), from /proc."""
    return [(protocol, local) for protocol, local, state in sockets_of(pids)
            if protocol.startswith('udp') or state == '0A']


def is_loopback(proto: str, local: str) -> bool:
    address = local.split(':')[0]
    if proto.endswith('6'):
        return address in ('00000000000000000000000001000000',)  # ::1
    return address == '0100007F'  # 127.0.0.1, little-endian hex


@pytest.fixture(scope='module')
def live(tmp_path_factory):
    """A recorded 1 kHz mock session with `exo-teleop view --save` watching it live."""
    tmp = tmp_path_factory.mktemp('view')
    udp = __import__('socket').SOCK_DGRAM
    port, web = free_port(), free_port()
    rrd = tmp / 'live.rrd'
    view = subprocess.Popen([*EXO, 'view', '--save', str(rrd), '--port', str(port),
                             '--web-port', str(web), '--duration', str(SESSION_S + 85)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(view.stdout), daemon=True)
    reader.start()
    # the session starts once the view subscribes: a view still importing rerun beside the
    # starting session saw none of its 8 s
    assert wait_for(lambda: any('view: live' in line for line in lines) or
                    view.poll() is not None, 60.0, 0.1), lines
    bringup = subprocess.run(
        [*EXO, 'bringup', '--duration', str(SESSION_S), '--record', str(tmp / 'bag'),
         '--log-dir', str(tmp / 'logs'),
         '--set', f'mock_hardware.socketcand_port={free_port()}',
         '--set', f'mock_hardware.elbow.port={free_port(udp)}',
         '--set', f'mock_hardware.hand.port={free_port(udp)}'],
        capture_output=True, text=True, timeout=SESSION_S + 120)
    sockets = listening_sockets([view.pid, *descendants_of(view.pid)]) if view.poll() is None \
        else None
    server = descendants_of(view.pid) if view.poll() is None else []
    view.send_signal(signal.SIGINT)
    view.wait(timeout=30)
    reader.join(timeout=10)  # to the end of its output
    out = ''.join(lines)
    # nothing left running: the viewer server ends with the view
    assert wait_for(lambda: not any(Path(f'/proc/{pid}').exists() for pid in server), 10.0)
    assert bringup.returncode == 0, bringup.stdout[-3000:] + bringup.stderr[-3000:]
    assert view.returncode == 0, out
    return {'bag': tmp / 'bag', 'rrd': rrd, 'view_output': out, 'sockets': sockets,
            'tmp': tmp}


@REALTIME
def test_live_view_received_the_bags_joint_states_decimated_to_30_hz(live):
    chunks = rrd_chunks(live['rrd'])
    states = [m for m in read_messages(live['bag'], ['/exo/joint_states'])]
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    bag = {}
    for m in states:
        msg = deserialize_message(m.data, JointState)
        bag[stamp_ns(msg)] = dict(zip(msg.name, msg.position, strict=True))
    for joint in JOINT_NAMES:
        seen = scalar_series(chunks, f'/plots/exo/joint_states/position/{joint}')
        matched = [t for t in seen if t in bag]
        # the same messages, so the same numbers (the MIT 16-bit position quantum is the
        # only rounding either went through, and both went through it once)
        # (how many is the host's: the view is a normal process beside the SCHED_FIFO loop
        # and emulator; a loaded CI host gave it 121 of ~1200 possible in one run, 40-50 per
        # second; a host four times slower 32, and 19 in a CI run: >= 5 to compare)
        assert len(matched) >= 0.9 * len(seen) and len(seen) >= 5, (len(seen), len(matched))
        np.testing.assert_allclose([seen[t] for t in matched],
                                   [bag[t][joint] for t in matched], rtol=0, atol=1e-12)
        span_s = (max(seen) - min(seen)) * 1e-9
        # decimated before deserializing: at most 30 per second live (+ one), from ~1 kHz
        assert len(seen) <= 30 * span_s + 2, (len(seen), span_s)
        assert len(bag) > 3 * len(seen)
    assert 'dropped' in live['view_output'], live['view_output']
    # the scene: the exoskeleton's skeleton and both cuff forces were drawn
    for entity in ('/world/exo', '/world/forces/exo/ft/elbow', '/world/forces/exo/ft/hand'):
        assert entity in chunks, sorted(chunks)[:40]


@REALTIME
def test_view_listens_on_loopback_only(live):
    sockets = live['sockets']
    assert sockets, 'view had exited before the check'
    assert any(proto.startswith('tcp') for proto, _ in sockets)  # the viewer's two ports
    outside = [s for s in sockets if not is_loopback(*s)]
    assert not outside, outside


@REALTIME
def test_view_bag_shows_every_recorded_exo_topic(live, tmp_path):
    counts = {}
    for m in read_messages(live['bag']):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    exo_topics = [t for t in counts if t.startswith('/exo/')]
    assert {'/exo/joint_states', '/exo/command', '/exo/ft/hand', '/exo/reference'} <= set(
        exo_topics)
    # every topic at the default 100 Hz; every message (--hz 0) of two 1 kHz ones that only
    # plot (all of them took 22 s of the CI run, most of it posing the 3-D scene 1000 times a
    # second)
    every = ['/exo/command', '/exo/reference']
    runs = {}
    for name, extra in (('default', []), ('every', ['--hz', '0', '--topics', *every])):
        rrd = tmp_path / f'{name}.rrd'
        out = subprocess.run([*EXO, 'view', str(live['bag']), '--no-serve', '--save', str(rrd),
                              *extra], capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        runs[name] = rrd_chunks(rrd)
    for topic in exo_topics:
        assert [e for e in runs['default'] if e.startswith(f'/plots{topic}/')], \
            f'{topic} not in the view'
    for topic in every:
        shown = [e for e in runs['every'] if e.startswith(f'/plots{topic}/')]
        rows = max(sum(b.num_rows for b in runs['every'][e]) for e in shown)
        assert rows == counts[topic], (topic, rows, counts[topic])  # one row per message


@REALTIME
def test_a_served_bag_view_stops_on_sigint_even_when_started_in_the_background(live):
    """`view BAG` serves until Ctrl-C. A non-interactive shell starts `cmd &` with SIGINT
    ignored (CI scripts, nohup): Python then raises no KeyboardInterrupt, and the view kept
    serving until --duration. Started that way, SIGINT must stop it,
    and its viewer server with it."""
    port, web = free_port(), free_port()
    view = subprocess.Popen([*EXO, 'view', str(live['bag']), '--port', str(port),
                             '--web-port', str(web), '--duration', '300', '--topics',
                             '/exo/joint_states'], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        assert wait_for(lambda: 'messages of' in view.stdout.readline(), 120.0, 0.0)
        server = descendants_of(view.pid)
        assert server, 'no viewer server below the view'
        view.send_signal(signal.SIGINT)
        assert view.wait(timeout=30) == 0
        assert wait_for(lambda: not any(Path(f'/proc/{pid}').exists() for pid in server), 10.0)
    finally:
        if view.poll() is None:
            view.kill()
            view.wait()


@pytest.mark.parametrize('argv, word', [
    (['--hz', '-1'], '--hz'), (['--no-serve'], '--no-serve'), (['/no/such/bag'], 'no such'),
    (['--topics', '/exo/nope'], '--topics'), (['--port', '0'], '--port')])
def test_bad_input_is_one_line_and_exit_2(argv, word):
    out = subprocess.run([*EXO, 'view', *argv], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out
    assert word in out.stderr and 'Traceback' not in out.stderr, out.stderr


def test_decimator_keeps_100_of_1000_per_second_and_counts_the_rest():
    d = Decimator(100.0)
    t = np.arange(0, 2.0, 0.001) + np.random.default_rng(0).uniform(0, 0.0004, 2000)
    kept = [d.keep('/x', s) for s in t]
    assert 199 <= sum(kept) <= 201 and d.dropped['/x'] == 2000 - sum(kept)
    assert Decimator(0.0).keep('/x', 0.0) and Decimator(0.0).keep('/x', 0.0)
    assert all(d.keep('/diagnostics', 5.0) for _ in range(10))  # never decimated


def test_skeleton_and_force_arrow_against_hand_computed_kinematics():
    exo = ExoModel()
    sk = Skeleton(exo)
    model = exo.model
    # at q = 0 every link origin is the sum of the joint placements (rotations included)
    R, p, expected = np.eye(3), np.zeros(3), [np.zeros(3)]
    for j in range(1, model.njoints):
        placement = model.jointPlacements[j]
        p = p + R @ placement.translation
        R = R @ placement.rotation
        expected.append(p.copy())
    sk.update(np.zeros(4))
    np.testing.assert_allclose(sk.points()[1:5], expected[1:5], atol=1e-12)
    # shoulder_1 by 90 deg turns everything after it by 90 deg about the first joint's z axis
    sk.update(np.array([np.pi / 2, 0, 0, 0]))
    axis_R = model.jointPlacements[1].rotation
    Rz = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    origin = model.jointPlacements[1].translation
    for i in range(1, 5):
        rotated = origin + axis_R @ Rz @ axis_R.T @ (expected[i] - origin)
        np.testing.assert_allclose(sk.points()[i], rotated, atol=1e-12)
    R_s, _ = sk.sensor_pose('hand_ft')
    f = np.array([1.0, -2.0, 3.0])
    np.testing.assert_allclose(force_arrow(R_s, f), 0.01 * (R_s @ f))
    assert np.isclose(np.linalg.norm(force_arrow(R_s, f)), 0.01 * np.linalg.norm(f))
    assert joint_vector(['elbow', 'shoulder_1'], [1, 2]) is None
    assert list(joint_vector(list(reversed(JOINT_NAMES)), [4, 3, 2, 1])) == [1, 2, 3, 4]


CHROMIUM = shutil.which('chromium') or shutil.which('chromium-browser')
XVFB = shutil.which('xvfb-run')
IMPORT = shutil.which('import')


def start_browser(script: str, fbdir: Path | None = None) -> subprocess.Popen:
    """`script` (bash) on a virtual display of 1400x900, in a process group of its own: the
    group is xvfb-run, Xvfb, bash and Chromium's processes, which stop_browser ends together
    (killing xvfb-run alone leaves Xvfb and Chromium running). With fbdir, Xvfb keeps its
    screen in fbdir/Xvfb_screen0 (read by framebuffer())."""
    screen = '-screen 0 1400x900x24' + (f' -fbdir {fbdir}' if fbdir is not None else '')
    return subprocess.Popen([XVFB, '-a', '-s', screen, 'bash', '-c', script],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


XWD_HEADER = struct.Struct('>25I')  # XWDFileHeader: 25 big-endian CARD32, then the name


def framebuffer(fbdir: Path) -> np.ndarray | None:
    """The virtual display's screen now, RGB uint8 (h, w, 3); None before Xvfb made it.
    Xvfb -fbdir maps its framebuffer to an XWD file, so reading it costs no X request and no
    image encoding (a screenshot with ImageMagick's import costs 0.07-0.15 s of CPU: beside a
    page being timed, that is CPU the page does not get)."""
    path = fbdir / 'Xvfb_screen0'
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    if len(data) < XWD_HEADER.size:
        return None
    (header_size, _, _, depth, width, height, _, byte_order, _, _, _, bits_per_pixel,
     bytes_per_line, _, red_mask, _, blue_mask, _, _, ncolors, *_) = XWD_HEADER.unpack_from(data)
    if (depth, bits_per_pixel, byte_order, red_mask, blue_mask) != (24, 32, 0, 0xff0000, 0xff):
        raise ValueError(f'{path}: not a 24-bit LSB-first BGRX screen (depth {depth}, '
                         f'{bits_per_pixel} bits per pixel, byte order {byte_order})')
    offset = header_size + 12 * ncolors  # an XWDColor is 12 bytes
    pixels = np.frombuffer(data, np.uint8, bytes_per_line * height, offset)
    bgrx = pixels.reshape(height, bytes_per_line // 4, 4)[:, :width]
    return bgrx[..., 2::-1]


def stop_browser(browser: subprocess.Popen, timeout_s: float) -> None:
    """Wait up to timeout_s for the browser's script to end, then end its whole group."""
    try:
        browser.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        pass
    try:
        os.killpg(browser.pid, signal.SIGKILL)  # its own group: what is left of it
    except ProcessLookupError:
        pass
    browser.wait()


def chromium_command(profile: Path) -> str:
    """Chromium in a 1400x900 window at the display's corner, software rasterizer, its own
    profile (the screenshots' regions assume that window)."""
    return (f'{CHROMIUM} --no-sandbox --use-angle=swiftshader --enable-unsafe-swiftshader '
            f'--ignore-gpu-blocklist --no-first-run --user-data-dir={profile} '
            '--window-position=0,0 --window-size=1400,900')


def drawn_fraction(region: np.ndarray) -> float:
    """Share of a screenshot region's pixels in colour (max - min channel > 0.3): the arm's
    links and the plots' lines. The viewer's own chrome, grid and text are grey: a page still
    loading, or plots without data, have none (checked on screenshots taken every 2 s). RGB in
    [0, 1], or uint8 (0-255)."""
    full_scale = 255 if region.dtype == np.uint8 else 1.0
    return float(np.mean(region.max(axis=2) - region.min(axis=2) > 0.3 * full_scale))


def view_regions(path: Path) -> dict:
    """The 3-D view's and the plots' regions of a 1400x900 screenshot of the view."""
    import matplotlib.image
    return regions(matplotlib.image.imread(str(path))[..., :3])


def regions(image: np.ndarray) -> dict:
    """The 3-D view's and the plots' regions of a 1400x900 RGB image of the view."""
    h, w = image.shape[:2]
    return {'3-D view': image[int(0.15 * h):int(0.85 * h), int(0.05 * w):int(0.35 * w)],
            'plots': image[int(0.1 * h):int(0.9 * h), int(0.45 * w):int(0.95 * w)]}


@REALTIME
@pytest.mark.skipif(not (CHROMIUM and XVFB and IMPORT), reason='Chromium, Xvfb or ImageMagick '
                    'not installed (make test installs them with apt-get; it could not here)')
def test_browser_shows_the_3d_view_and_the_plots(live, tmp_path):
    """A real browser (Chromium, software rasterizer, in a virtual X display) opens the view
    of the recorded session; a screenshot every 2 s until both the 3-D view (the arm, >= 1 %
    of its region in colour) and the plots (their lines, >= 0.5 %) are drawn, at most 120 s.
    The view shows /exo/joint_states and /exo/command only (the arm, two plots): with every
    topic the plots' lines took 24-50 s to appear here and a CI run 81 s for the test."""
    port, web = free_port(), free_port()
    view = subprocess.Popen([*EXO, 'view', str(live['bag']), '--port', str(port),
                             '--web-port', str(web), '--duration', '300', '--topics',
                             '/exo/joint_states', '/exo/command'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    browser = None
    try:
        line = view.stdout.readline()
        assert 'http://127.0.0.1' in line, line
        url = line.split('open ', 1)[1].strip()
        assert wait_for(lambda: 'messages of' in view.stdout.readline(), 120.0, 0.0)
        shot, stop = tmp_path / 'view.png', tmp_path / 'stop'
        profile = tmp_path / 'chromium'
        script = (f'{chromium_command(profile)} "{url}" & b=$!; '
                  f'for i in $(seq 60); do sleep 2; import -window root {tmp_path}/next.png && '
                  f'mv {tmp_path}/next.png {shot}; [ -e {stop} ] && break; done; kill $b')
        browser = start_browser(script)
        wanted = {'3-D view': 0.01, 'plots': 0.005}
        drawn, seen = {}, None
        while browser.poll() is None:
            time.sleep(0.5)
            if not shot.exists() or shot.stat().st_mtime_ns == seen:
                continue
            seen = shot.stat().st_mtime_ns
            drawn = {name: drawn_fraction(region) for name, region in view_regions(shot).items()}
            if all(drawn[name] >= share for name, share in wanted.items()):
                stop.touch()
                break
        stop_browser(browser, 30.0)
        shutil.copy(shot, REPO / 'out' / 'view_screenshot.png') if (REPO / 'out').is_dir() \
            else None
        assert all(drawn.get(name, 0.0) >= share for name, share in wanted.items()), drawn
    finally:
        if browser is not None:
            stop_browser(browser, 0.0)
        view.send_signal(signal.SIGINT)
        try:
            view.wait(timeout=30)
        except subprocess.TimeoutExpired:
            view.kill()  # not left running: its viewer server dies with it
            view.wait()
            raise
    time.sleep(0.1)


@REALTIME
def test_bringup_view_opens_the_view_with_the_session(tmp_path):
    """`bringup --view`: the URL is printed and the view child shows the session's messages."""
    grpc, web = free_port(), free_port()
    out = subprocess.run([*EXO, 'bringup', '--lockstep', '--rate', '1', '--duration', '2',
                          '--view', '--view-ports', f'{grpc},{web}', '--log-dir',
                          str(tmp_path / 'logs')], capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    assert f'view: open http://127.0.0.1:{web}/?url=' in out.stdout, out.stdout
    # the session starts once the view subscribes, so that the view has all of it
    assert out.stdout.index('view: live; starting the session') < \
        out.stdout.index('lockstep: '), out.stdout
    # and the loop, publishing to DDS itself in lockstep, began once the view was matched
    compose_log = (tmp_path / 'logs' / 'compose.log').read_text()
    assert 'compose: /exo/joint_states matched outside after' in compose_log, compose_log[-2000:]
    log = (tmp_path / 'logs' / 'view.log').read_text()
    shown = int(log.split('view: ')[-1].split(' messages shown')[0])
    assert shown > 100, log[-2000:]
    refused = subprocess.run([*EXO, 'bringup', '--view', '--view-ports', '5,5'],
                             capture_output=True, text=True, timeout=60)
    assert refused.returncode == 2 and '--view-ports' in refused.stderr, refused.stderr
