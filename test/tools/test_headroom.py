"""The operator keeps a core: beside a default recorded 1 kHz mock session, a person's tools
answer. With the session running (its live view on, `bringup --record --view`):
- the view's page, opened in Chromium (already running, as a person's browser is), draws its
  3-D view and its plots within 15 s (the screen's regions, as test_view.py judges them, read
  once a second from the virtual display's framebuffer);
- `exo-teleop ctl status` answers within 3 s and `ctl disable` within 2 s, while the browser
  loads the page;
- the session's bag holds at least 950 joint states per second.

These bounds are a person's, on the 2-core test machine: they hold when the machine gives the
session its cores. A virtual machine whose host is busy elsewhere runs everything slower, and
then no code meets them (at 1.7 times slower than when quiet the page did not draw in 30 s;
at 1.1-1.26 it drew in 9-14 s, close to the bound). So the test times a fixed workload that uses
none of the project's code (HOST_WORKLOAD_S) before the session and after it: every bound
met passes whatever the machine's speed; a bound missed fails, unless the machine ran the
workload more than HOST_SLOWER times slower than it does when quiet, before or after the
session, and then the test skips with the figures instead of judging. Above HOPELESS times
slower before the session it skips at once (no run drew in time above 1.26: at 1.3 the page
drew in 21 s, at 1.26-1.54 in 25-27 s, at 1.7 not in 30 s; such a run could only skip, 60-90
s later, in a CI run near its time limit)."""

import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from ros_helpers import (
    HOST_WORKLOAD_S,
    free_port,
    judged_on_a_working_host,
    output_of,
    start_logged,
    wait_for,
    workload_now_s,
)
from test_view import (
    CHROMIUM,
    XVFB,
    chromium_command,
    drawn_fraction,
    framebuffer,
    regions,
    start_browser,
    stop_browser,
)

from exo_teleop.bag.reader import read_messages

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone

REPO = Path(__file__).resolve().parents[2]
EXO = [sys.executable, '-m', 'exo_teleop.tools.cli']
SESSION_S = 30.0
DRAW_BOUND_S = 15.0
STATUS_BOUND_S, DISABLE_BOUND_S = 3.0, 2.0
STATES_PER_S = 950.0
WANTED = {'3-D view': 0.01, 'plots': 0.005}  # drawn share of each region (test_view.py)
HOST_SLOWER = 1.08  # quiet runs read up to 1.04; at 1.1-1.54 drawn in 9-14 s or 21-27 s
HOPELESS = 1.3  # the slowest host any run drew in time on: 1.26 (13 s); at 1.3, 21 s
SHOT_EVERY_S = 1.0  # looks at the screen


def timed_ctl(*args) -> tuple[float, subprocess.CompletedProcess]:
    start = time.monotonic()
    out = subprocess.run([*EXO, 'ctl', *args], capture_output=True, text=True, timeout=60)
    return time.monotonic() - start, out


def boot_s() -> float:
    """CLOCK_BOOTTIME [s], the clock of /proc/uptime, which the browser's script stamps by."""
    return time.clock_gettime(time.CLOCK_BOOTTIME)


def first_drawn_s(fbdir: Path, opened_s: float, until_s: float) -> tuple[float, dict, object]:
    """Seconds from the page's opening to the first look at the screen (once a second) with
    both regions drawn; inf if none until until_s after the opening. Also the shares drawn
    and the screen of the last look."""
    drawn, screen = {}, None
    next_s = boot_s()
    while next_s - opened_s < until_s:
        time.sleep(max(0.0, next_s - boot_s()))
        taken_s, screen = boot_s(), framebuffer(fbdir)
        next_s += SHOT_EVERY_S
        drawn = {k: drawn_fraction(r) for k, r in regions(screen).items()}
        if all(drawn[k] >= share for k, share in WANTED.items()):
            return taken_s - opened_s, drawn, screen
    return float('inf'), drawn, screen


def browser_script(tmp: Path) -> str:
    """Chromium, running (on a blank page) as a person's browser is. The page opens in it, in
    a new tab, when the test writes its URL to tmp/open; the uptime of that moment [10 ms]
    goes to tmp/opened."""
    chromium = chromium_command(tmp / 'profile')
    stamp = 'read up _ < /proc/uptime; t=${up/./}'
    return (f'{chromium} about:blank & b=$!; n=0; '
            f'while [ ! -e {tmp}/stop ] && [ $n -lt 600 ]; do n=$((n + 1)); sleep 0.1; '
            f'if [ -e {tmp}/open ] && [ ! -e {tmp}/opened ]; then {stamp}; '
            f'echo $t > {tmp}/opened; {chromium} "$(cat {tmp}/open)" & fi; done; kill $b')


def browser_up(fbdir: Path) -> bool:
    """Whether the screen shows a window (not the bare black display)."""
    screen = framebuffer(fbdir)
    return screen is not None and float(screen.mean()) > 0.2 * 255


def bag_states_per_s(bag: Path) -> float:
    """Joint states per second in the bag over the session, less its first and last 2 s."""
    t_s = np.sort([m.log_time_ns for m in read_messages(bag, topics=['/exo/joint_states'])])
    t_s = t_s / 1e9
    steady = t_s[(t_s > t_s[0] + 2.0) & (t_s < t_s[-1] - 2.0)]
    return (len(steady) - 1) / (steady[-1] - steady[0])


@pytest.mark.skipif(not (CHROMIUM and XVFB), reason='Chromium or Xvfb not installed (make test '
                    'installs them with apt-get; it could not here)')
def test_beside_a_session_the_view_draws_and_ctl_answers_in_a_persons_time(tmp_path):
    workload_s = workload_now_s()
    if workload_s > HOPELESS * HOST_WORKLOAD_S:
        pytest.skip(f'headroom not judged: the machine ran the fixed workload in '
                    f'{workload_s * 1e3:.0f} ms against {HOST_WORKLOAD_S * 1e3:.0f} ms when '
                    f'quiet, over {HOPELESS:g} times slower')
    grpc, web = free_port(), free_port()
    bringup = start_logged([*EXO, 'bringup', '--duration', str(SESSION_S), '--record',
                            str(tmp_path / 'bag'), '--view', '--view-ports', f'{grpc},{web}',
                            '--log-dir', str(tmp_path / 'logs')], tmp_path / 'bringup.out')
    browser = None
    fbdir = tmp_path / 'fb'
    fbdir.mkdir()
    try:
        assert wait_for(lambda: 'motors enabled' in output_of(bringup) or
                        bringup.poll() is not None, 120.0, 0.1), output_of(bringup)[-3000:]
        url = re.search(r'view: open (\S+)', output_of(bringup))
        assert url and 'motors enabled' in output_of(bringup), output_of(bringup)[-3000:]
        browser = start_browser(browser_script(tmp_path), fbdir)
        assert wait_for(lambda: browser_up(fbdir), 60.0, 0.2), 'the browser did not start'
        time.sleep(2.0)  # settled, as a person's browser is before they open the page
        (tmp_path / 'url').write_text(url.group(1))
        (tmp_path / 'url').rename(tmp_path / 'open')  # whole, at once
        status_s, status = timed_ctl('status')  # while the browser loads the page
        disable_s, disable = timed_ctl('disable')
        enable_s, enable = timed_ctl('enable')
        assert wait_for(lambda: (tmp_path / 'opened').exists(), 10.0, 0.05)
        opened_s = int((tmp_path / 'opened').read_text()) / 100.0
        drawn_s, drawn, screen = first_drawn_s(fbdir, opened_s, DRAW_BOUND_S + 15.0)
        (tmp_path / 'stop').touch()
        assert wait_for(lambda: bringup.poll() is not None, SESSION_S + 60.0, 0.2)
    finally:
        if browser is not None:
            (tmp_path / 'stop').touch()
            stop_browser(browser, 20.0)
        if bringup.poll() is None:
            bringup.terminate()
            bringup.wait(timeout=60)
    if screen is not None and (REPO / 'out').is_dir():
        import matplotlib.image
        matplotlib.image.imsave(REPO / 'out' / 'headroom_screenshot.png', screen)
    assert status.returncode == 0 and 'motors ' in status.stdout, status
    assert disable.returncode == 0 and 'ok' in disable.stdout, disable
    assert enable.returncode == 0, enable
    assert bringup.returncode == 0, output_of(bringup)[-3000:]
    states_per_s = bag_states_per_s(tmp_path / 'bag')
    figures = (f'drawn {drawn_s:.1f} s {drawn}, ctl status {status_s:.2f} s, disable '
               f'{disable_s:.2f} s, enable {enable_s:.2f} s, bag {states_per_s:.0f} joint '
               f'states/s')
    if (REPO / 'out').is_dir():  # the figures of the last run, judged or not
        (REPO / 'out' / 'headroom.txt').write_text(
            f'{figures}; fixed workload {workload_s * 1e3:.0f} ms before the session\n')

    def check():
        assert drawn_s <= DRAW_BOUND_S, figures
        assert status_s <= STATUS_BOUND_S and disable_s <= DISABLE_BOUND_S, figures
        assert states_per_s >= STATES_PER_S, figures
    judged_on_a_working_host(check, 'the headroom', before_s=workload_s,
                             slower=HOST_SLOWER)
