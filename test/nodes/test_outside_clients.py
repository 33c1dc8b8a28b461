"""Outside subscribers of a default session (mock, the 1 kHz loop, recorded): three clients,
each subscribed to every /exo topic at SCHED_FIFO 30 (bench/outside_client.py), get each
topic at rt_loop's outside rate through the broadcaster (nodes/broadcast.py), and the loop
process publishes nothing to DDS itself. What the loop's rate does with and without them is
measured in bench/bench_loop.py (its "outside clients" rows)."""

import json
import sys
import time
import warnings

import pytest
from repo_paths import REPO
from ros_helpers import judged_on_a_working_host, workload_now_s
from test_node_graph import Bringup, loop_held, loop_rate_hz

from exo_teleop.tools.session_diagnostics import read_session_diagnostics

sys.path.insert(0, str(REPO / 'bench'))
import outside_client  # noqa: E402

REALTIME = pytest.mark.realtime  # a session judged in real time: `make test` runs it alone

OUTSIDE_RATE_HZ = 50.0  # rt_loop's default (config/bringup.yaml)
CLIENTS = 3
COUNT_S = 6.0
HOST_SLOWER = 1.3  # judged up to this much slower than quiet (the comment at the check)


def bag_rates(bag, start_s: float, end_s: float) -> dict:
    """Messages per second of each /exo topic in the bag (every message the loop published),
    by log time in [start_s, end_s)."""
    from exo_teleop.bag.reader import read_messages
    counts = {}
    for m in read_messages(bag):
        if m.topic.startswith('/exo/') and start_s <= m.log_time_ns * 1e-9 < end_s:
            counts[m.topic] = counts.get(m.topic, 0) + 1
    return {t: n / (end_s - start_s) for t, n in counts.items()}


def compose_line(logs, prefix: str) -> dict:
    lines = (logs / 'compose.log').read_text().splitlines()
    return json.loads(next(line for line in reversed(lines)
                           if line.startswith(prefix))[len(prefix):])


@REALTIME
def test_three_outside_clients_get_the_outside_rate_from_the_broadcaster(tmp_path):
    workload_s = workload_now_s()  # the host's speed before the session, too
    run = Bringup(tmp_path, '--duration', '18')
    run.wait_enabled()
    time.sleep(1.0)
    clients = outside_client.start(CLIENTS)
    try:
        outside_client.wait_counting(clients)  # imported, found every topic
        time.sleep(COUNT_S)
    finally:
        results = outside_client.stop(clients)
    assert run.wait(120) == 0, run.output()
    # judged where the host held the loop (docs/node-graph.md's rule): on a host short of
    # CPU the broadcaster, below the loop and the emulator, is starved with the clients
    diag = read_session_diagnostics(str(run.bag))
    if not loop_held(diag):
        pytest.skip(f'the host did not hold the loop: {loop_rate_hz(diag):.0f} Hz (median), '
                    'the outside rates are not judged')
    # each client answered (a client slow to stop says where it was: its stacks)
    assert all(r['topics'] is not None for r in results), [r.get('stuck') for r in results]
    for r in results:
        if 'stuck' in r:  # in the summary's warnings, whatever the rest decides
            warnings.warn(f"an outside client took over 10 s to stop after SIGINT:\n"
                          f"{r['stuck']}", stacklevel=1)
    start_s = max(r['start_unix_s'] for r in results)
    end_s = min(r['end_unix_s'] for r in results)
    published = bag_rates(run.bag, start_s, end_s)
    fast = [t for t, hz in published.items() if hz > 2 * OUTSIDE_RATE_HZ]
    assert {'/exo/joint_states', '/exo/command'} <= set(fast), published
    outside = compose_line(run.logs, 'compose: outside ')
    broadcast = compose_line(run.logs, 'broadcast: ')
    counts = (outside, broadcast)

    def check():
        for k, result in enumerate(results):
            for topic, hz in published.items():
                expected = min(OUTSIDE_RATE_HZ, hz)
                assert topic in result['hz'], (k, topic, sorted(result['hz']))
                # at least 95 % of the outside rate, never more than it (and its first burst)
                assert 0.95 * expected <= result['hz'][topic] <= 1.05 * expected + 2.0, \
                    (k, topic, result['hz'][topic], hz, counts)
        # the loop process handed every outside message to the broadcaster: none was dropped
        # for want of room (it kept up), and it never published on DDS itself (no DDS writer)
        assert outside['sent'] > OUTSIDE_RATE_HZ * COUNT_S * len(fast), counts
        assert outside['dropped'] <= 0.01 * outside['sent'], counts
        assert outside['thinned'] > outside['sent'], counts
        assert broadcast['published'] + broadcast['superseded'] >= 0.99 * outside['sent'], \
            counts
    # the broadcaster and the clients run below the loop and the emulator: a slow machine
    # (HOST_SLOWER, before or after the session) starves them, not the code (a CI run at
    # 2.4x: a client got 46.7 Hz of 47.5, then the loop dropped 315 of 8432; passed at
    # 1.34x; one at 1.44x by the next test: the loop dropped 155 of 8504, a client 36.9 Hz)
    judged_on_a_working_host(check, 'the outside rates', before_s=workload_s,
                             slower=HOST_SLOWER)
    assert end_s - start_s > 0.5 * COUNT_S, (start_s, end_s)  # they counted together


def test_a_client_that_does_not_stop_says_where_it_is_and_the_others_still_answer():
    """Two clients, no session (each finds no topic and counts nothing); one is frozen
    (SIGSTOP) before the SIGINT: it is killed after the timeout, its result has no topics
    and carries its stacks; the other's result is whole, without them."""
    import os
    import signal
    clients = outside_client.start(2, find_s=1.0)
    outside_client.wait_counting(clients)
    os.kill(clients[0].pid, signal.SIGSTOP)
    frozen, answered = outside_client.stop(clients, timeout_s=8.0, dump_after_s=5.0)
    assert frozen['topics'] is None and frozen['hz'] == {}, frozen
    assert f'Process {clients[0].pid}' in frozen['stuck'], frozen  # py-spy's header
    assert 'killed 3 s after the dump' in frozen['stuck'], frozen
    assert answered['topics'] == {} and 'stuck' not in answered, answered
    assert clients[0].returncode == -signal.SIGKILL and clients[1].returncode == 0
