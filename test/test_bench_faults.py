"""bench/bench_faults.py's scoring of link losses nobody injected, on hand-written logs."""

import importlib.util

from repo_paths import REPO


def bench():
    spec = importlib.util.spec_from_file_location('bench_faults',
                                                  REPO / 'bench' / 'bench_faults.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_link_loss_is_the_hosts_only_when_the_follower_stalled_through_it(tmp_path):
    """link_timeout_s 0.1. Losses at 100.0 (injected: 99.9-101.5 +1 s), 200.0 (remote_sim
    stalled 183 ms, ending at 200.05: overlaps), 300.0 (a 60 ms stall: too short) and 400.0
    (a 200 ms stall that ended at 399.0: long before)."""
    loss = '[WARN] [{:.6f}] [teleop_bridge]: no follower wrench for 100 ms (or clutch out): ' \
        'feedback fades to zero'
    (tmp_path / 'compose.log').write_text('\n'.join([
        '[INFO] [99.000000] [rt_loop]: started',
        *(loss.format(t) for t in (100.0, 200.0, 300.0, 400.0)),
        'compose: published {}']))
    stall = '[WARN] [{:.6f}] [remote_sim]: stalled {} ms: no follower wrench published meanwhile'
    (tmp_path / 'remote_sim.log').write_text('\n'.join([
        stall.format(200.05, 183), stall.format(300.0, 60)]))
    (tmp_path / 'remote_sim.1.log').write_text(stall.format(399.0, 200) + '\n')
    records = [{'fault': 'teleop link loss', 't_s': 99.95, 'until_s': 101.5},
               {'fault': 'silent motor 1', 't_s': 299.0, 'until_s': 301.0}]
    causes = bench().link_losses_by_cause(tmp_path, records, 0.1)
    assert causes['not_injected'] == 3
    assert causes['follower_starved'] == 1
    assert causes['unexplained'] == [300.0, 400.0]
    assert sorted(causes['follower_stalls_ms']) == [60, 183, 200]
