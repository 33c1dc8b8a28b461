"""`exo-teleop bringup --teleop` with `teleop_bridge.remote=zenoh`, as a user runs the demo
across the Zenoh link on one host: the bringup makes the deployment (CA, certificates, a
router on 127.0.0.1) and runs the simulated follower behind its own link; `link status` and
`ctl status` show the link (up, the peer, the round trip, certificate days), and the bag
holds the follower's wrench, the feedback it made and the link's round trip."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from netstar import Output, stop

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone


def cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'exo_teleop.tools.cli', *args],
                          capture_output=True, text=True, timeout=60)


def test_a_session_across_the_zenoh_link_on_one_host(tmp_path):
    import numpy as np

    from exo_teleop.tools.report_cmd import load_series, metrics
    bag, logs = tmp_path / 'bag', tmp_path / 'logs'
    session = subprocess.Popen(
        [sys.executable, '-m', 'exo_teleop.tools.cli', 'bringup', '--teleop', '--duration',
         '120', '--record', str(bag), '--log-dir', str(logs), '--set',
         'teleop_bridge.remote=zenoh'], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, env=dict(os.environ))
    out = Output(session)
    try:
        out.wait_for('motors enabled', 120.0)
        end = time.monotonic() + 30.0
        while time.monotonic() < end:  # the link's first round trips
            link = cli('link', 'status', '--timeout', '5')
            if 'link        up' in link.stdout and 'round trip not' not in link.stdout:
                break
            time.sleep(1.0)
        ctl = cli('ctl', 'status', '--timeout', '5')
    finally:
        text = out.text() + stop(session, signal.SIGINT, 90.0)
    assert session.returncode == 0, text[-3000:]
    assert link.returncode == 0, link
    lines = link.stdout.splitlines()
    assert any(line.startswith('link        up, peer follower, round trip ') and
               'ms p50 / p99' in line for line in lines), link.stdout
    assert any(line.startswith('certs       days left: own 365, peer 365') for line in lines), \
        link.stdout
    assert 'refused     none' in lines, link.stdout
    assert 'link        up, peer follower' in ctl.stdout, ctl.stdout
    # the deployment the bringup made: keys 0600, in the session's log directory
    assert oct((logs / 'zenoh' / 'certs' / 'leader.key').stat().st_mode & 0o777) == '0o600'
    data = load_series(bag)
    series = data['series']
    assert len(series['/teleop/follower/wrench']['t']) > 200
    assert np.abs(series['/teleop/feedback_torque']['values']['effort']).max() > 0.0
    m = metrics(data)
    assert 0.0 < m['link_rtt_ms']['p50'] < 1000.0, json.dumps(m['link_rtt_ms'])
