"""bench/bench_faults.py's scoring (link losses nobody injected, driver faults in the log, counters
across a restarted node), on hand-written logs and values."""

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
    # the session's shutdown stops the follower first: a loss logged after its end is not one
    (tmp_path / 'compose.log').write_text((tmp_path / 'compose.log').read_text().replace(
        'compose: published', loss.format(500.0) + '\ncompose: published'))
    assert bench().link_losses_by_cause(tmp_path, records, 0.1, 450.0) == causes
    # nor one before the campaign's start (the follower still starting): 200.0 drops out
    early = bench().link_losses_by_cause(tmp_path, records, 0.1, 450.0, 250.0)
    assert early['not_injected'] == 2 and early['follower_starved'] == 0
    assert causes['follower_starved'] == 1
    assert causes['unexplained'] == [300.0, 400.0]
    assert sorted(causes['follower_stalls_ms']) == [60, 183, 200]


def test_a_driver_fault_logged_in_time_counts_as_detected_though_the_bench_missed_it(tmp_path):
    """Three motor errors the bench did not see live: one the driver logged 0.2 s after the
    injection (detected), one it logged 5 s after the hold ended (past the 3 s grace: not),
    and one with another code in the window (not: not this fault)."""
    fault_line = '[ERROR] [{:.6f}] [motor_driver]: FAULT: motor 3 (shoulder_3) error {}: x; ' \
        'all motors at zero torque until ~/enable'
    (tmp_path / 'compose.log').write_text('\n'.join([
        fault_line.format(100.2, 5), fault_line.format(206.5, 1), fault_line.format(300.3, 2),
        'compose: published {}']))
    faults = [{'name': f'motor error {c}', 'detect': ('driver_error', f'error {c}')}
              for c in (1, 4, 5)]
    records = [{'fault': 'motor error 5', 't_s': 100.0, 'until_s': 101.5, 'detected': False},
               {'fault': 'motor error 1', 't_s': 200.0, 'until_s': 201.5, 'detected': False},
               {'fault': 'motor error 4', 't_s': 300.0, 'until_s': 301.5, 'detected': False}]
    bench().detections_from_log(tmp_path / 'compose.log', records, faults)
    assert [r['detected'] for r in records] == [True, False, False]
    assert records[0]['detected_in_log'] and 'detected_in_log' not in records[1]


def test_a_rejection_an_observer_apart_logged_counts_as_detected(tmp_path):
    """A wrong-frame wrench at 100 s that the restarted observer (its own log, .2) rejected
    at 100.6 s, before its first /diagnostics; one at 200 s that nobody logged."""
    (tmp_path / 'compose.log').write_text('compose: published {}\n')
    (tmp_path / 'momentum_observer.2.log').write_text(
        "[WARN] [100.600000] [momentum_observer]: /exo/ft/hand rejected: frame_id "
        "'exo_base', expected 'hand_ft'\n")
    faults = [{'name': 'wrong-frame wrench', 'detect': ('counter', 'rejected_wrenches'),
               'log': ('/exo/ft/hand rejected: ', 'frame_id')}]
    records = [{'fault': 'wrong-frame wrench', 't_s': 100.0, 'until_s': 101.5, 'detected': False},
               {'fault': 'wrong-frame wrench', 't_s': 200.0, 'until_s': 201.5, 'detected': False}]
    bench().detections_from_log(tmp_path / 'compose.log', records, faults)
    assert [r['detected'] for r in records] == [True, False]


def test_a_restarted_node_counts_on_from_its_earlier_incarnation():
    """The observer rejected 48 wrenches, was killed and restarted (its diagnostics count from
    0 again), then rejected 45 more: 93 in all, so an injection made at 48 is detected."""
    timeline = bench().Timeline()
    for t, value in enumerate((0, 30, 48, 48, 0, 20, 45)):
        timeline.add(float(t), 'momentum_observer: observer', {'rejected_wrenches': str(value)})
    assert timeline.counter('rejected_wrenches') == 48 + 45
    timeline.add(7.0, 'momentum_observer: observer', {'rejected_wrenches': '45'})
    assert timeline.counter('rejected_wrenches') == 93  # unchanged: still 93


def test_the_timeline_takes_the_loops_gap_not_the_threadless_drivers_zero():
    """In the loop the driver has no thread of its own and reports a 0 ms gap: the loop's 7 ms
    is the gap around an injection at 100.0 s; a window with no report has none (None); the
    mock's torque edges come as a space-separated list of wall-clock steps."""
    timeline = bench().Timeline()
    timeline.add(100.6, 'rt_loop: loop', {'window_max_gap_ms': '7.00', 'rate_hz': '800.0'})
    timeline.add(100.7, 'motor_driver: loop', {'thread_window_max_gap_ms': '0.00',
                                              'loop_rate_hz': '801.0'})
    timeline.add(100.8, 'mock_hardware: plant', {'plant_window_max_gap_ms': '2.50',
                                                 'torque_off_at_s': '99.5 100.0045 100.2'})
    assert timeline.worst_loop_gap_ms(100.0, 100.1) == 7.0
    assert timeline.worst_plant_gap_ms(100.0, 100.1) == 2.5
    assert abs(timeline.slowest_cycle_s(100.0, 100.1) - 1.0 / 800.0) < 1e-12
    assert abs(timeline.zero_time(100.0, 101.0) - 0.0045) < 1e-9
    assert timeline.worst_loop_gap_ms(200.0, 200.1) is None
    driver_only = bench().Timeline()  # a driver in a process of its own: its thread's gap
    driver_only.add(100.7, 'motor_driver: loop', {'thread_window_max_gap_ms': '4.00'})
    assert driver_only.worst_loop_gap_ms(100.0, 100.1) == 4.0


def test_a_counter_that_rose_in_the_bag_counts_as_detected_though_the_bench_missed_it():
    """Wrong-frame wrenches injected at 100 s (hold to 101.5 s): the observer's
    rejected_wrenches went 48 -> 0 (restarted at 99 s) -> 45 by 101.0 s: detected. Injected at
    200 s: the counter stayed at 45, so not; nor does a drop count as a rise."""
    module = bench()
    timeline = module.Timeline()
    for t, value in ((98.0, 48), (99.5, 0), (100.4, 0), (101.0, 45), (199.0, 45),
                     (201.0, 45), (205.0, 3)):
        timeline.add(t, 'momentum_observer: observer', {'rejected_wrenches': str(value)})
    faults = [{'name': 'wrong-frame wrench', 'detect': ('counter', 'rejected_wrenches')}]
    records = [{'fault': 'wrong-frame wrench', 't_s': 100.0, 'until_s': 101.5, 'detected': False},
               {'fault': 'wrong-frame wrench', 't_s': 200.0, 'until_s': 201.5, 'detected': False}]
    module.detections_from_timeline(timeline, records, faults)
    assert [r['detected'] for r in records] == [True, False]
    assert records[0]['detected_in_bag']
    # garbage frames: the word 'malformed' names the bus's 'malformed_frames' (a key's start)
    timeline.add(300.0, 'motor_driver: bus can0', {'malformed_frames': '0'})
    timeline.add(301.0, 'motor_driver: bus can0', {'malformed_frames': '7'})
    assert timeline.counter_rose('malformed', 300.0, 302.0)
    assert timeline.counter('malformed') == 7
