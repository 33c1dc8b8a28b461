"""bench/bench_faults.py's scoring from a session's structured record (link losses nobody
injected, driver faults the bench missed live, counters across a restarted node), on
hand-written /diagnostics values and a hand-written bag."""

import importlib.util

from repo_paths import REPO


def bench():
    spec = importlib.util.spec_from_file_location('bench_faults',
                                                  REPO / 'bench' / 'bench_faults.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_link_loss_is_the_hosts_only_when_the_follower_stalled_through_it():
    """link_timeout_s 0.1. The bridge reported losses at 100.0 (injected: 99.9-101.5 +1 s),
    200.0 (the follower stalled 183 ms, ending at 200.05: overlaps), 300.0 (a 60 ms stall:
    too short) and 400.0 (a 200 ms stall that ended at 399.0: long before)."""
    module = bench()
    timeline = module.Timeline()
    timeline.add(150.0, 'teleop_bridge: link', {'link_losses': '1', 'link_lost_at_s': '100.000'})
    timeline.add(450.0, 'teleop_bridge: link', {'link_losses': '4', 'link_lost_at_s':
                                                '100.000 200.000 300.000 400.000'})
    # and the gap while the bench had the follower killed and restarted (99.95-104.0): not a
    # stall of the host's, so not among them
    stalls = [(100.0, 103.9), (200.05 - 0.183, 200.05), (300.0 - 0.06, 300.0),
              (399.0 - 0.2, 399.0)]
    records = [{'fault': 'teleop link loss', 't_s': 99.95, 'until_s': 101.5,
                'recovered_s': 104.0},
               {'fault': 'silent motor 1', 't_s': 299.0, 'until_s': 301.0}]
    causes = module.link_losses_by_cause(timeline, stalls, records, 0.1)
    assert causes['not_injected'] == 3
    # the session's shutdown stops the follower first: a loss after its end is not one
    timeline.add(510.0, 'teleop_bridge: link', {'link_lost_at_s': '200.000 300.000 400.000 '
                                                '500.000'})
    assert module.link_losses_by_cause(timeline, stalls, records, 0.1, 450.0) == causes
    # nor one before the campaign's start (the follower still starting): 200.0 drops out
    early = module.link_losses_by_cause(timeline, stalls, records, 0.1, 450.0, 250.0)
    assert early['not_injected'] == 2 and early['follower_starved'] == 0
    assert causes['follower_starved'] == 1
    assert causes['unexplained'] == [300.0, 400.0]
    assert sorted(causes['follower_stalls_ms']) == [60, 183, 200]


def test_the_followers_stalls_are_the_gaps_in_its_own_wrench_stamps(tmp_path):
    """A bag whose /teleop/follower/wrench is stamped every 2 ms from 100 s, but for one
    gap of 120 ms (from 101.0 s) and one of 40 ms (at 102.0 s: not over 50 ms); the bag's
    receive times are out of step with the stamps (the link delivered late): the stamps
    decide."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import serialize_message

    from exo_teleop.bag.writer import BagWriter
    stamps = [100.0 + 0.002 * i for i in range(501)]  # to 101.0
    stamps += [101.12 + 0.002 * i for i in range(441)]  # 101.12 to 102.0
    stamps += [102.04 + 0.002 * i for i in range(100)]
    with BagWriter(tmp_path / 'bag') as bag:
        bag.add_topic('/teleop/follower/wrench', 'geometry_msgs/msg/WrenchStamped')
        for i, t in enumerate(stamps):
            msg = WrenchStamped()
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), round((t % 1) * 1e9)
            received_ns = round((100.0 + 0.0021 * i) * 1e9)
            bag.write('/teleop/follower/wrench', serialize_message(msg), received_ns)
    stalls = bench().follower_stalls(tmp_path / 'bag')
    assert len(stalls) == 1
    (start, end), = stalls
    assert abs(start - 101.0) < 1e-6 and abs(end - 101.12) < 1e-6


def test_a_fault_the_bag_reported_in_time_counts_as_detected_though_the_bench_missed_it():
    """Three motor errors the bench did not see live: the driver reported one at ERROR 0.6 s
    after the injection (detected), one 5 s after the hold ended (past the 3 s grace: not),
    and one with another code in the window (not: not this fault). A WARN naming the code is
    not a driver fault. A stale hand sensor reported at WARN in time is detected."""
    module = bench()
    timeline = module.Timeline()
    text = 'motor 3 (shoulder_3) error {}: x; all motors at zero torque until ~/enable'
    timeline.add(100.6, 'motor_driver: shoulder_3', {}, 2, text.format(5))
    timeline.add(206.5, 'motor_driver: shoulder_3', {}, 2, text.format(1))
    timeline.add(300.3, 'motor_driver: shoulder_3', {}, 2, text.format(2))
    timeline.add(300.4, 'motor_driver: shoulder_3', {}, 1, text.format(4))
    timeline.add(400.5, 'ft_sensor: hand', {}, 1, 'stale: no record for 120 ms')
    timeline.add(400.5, 'ft_sensor: elbow', {}, 0, 'stale?')  # OK: not an alarm
    faults = [*({'name': f'motor error {c}', 'detect': ('driver_error', f'error {c}')}
                for c in (1, 4, 5)),
              {'name': 'sensor stall (hand)', 'detect': ('diag', 'ft_sensor: hand', 'stale')},
              {'name': 'sensor stall (elbow)', 'detect': ('diag', 'ft_sensor: elbow', 'stale')}]
    records = [{'fault': 'motor error 5', 't_s': 100.0, 'until_s': 101.5, 'detected': False},
               {'fault': 'motor error 1', 't_s': 200.0, 'until_s': 201.5, 'detected': False},
               {'fault': 'motor error 4', 't_s': 300.0, 'until_s': 301.5, 'detected': False},
               {'fault': 'sensor stall (hand)', 't_s': 400.0, 'until_s': 401.5,
                'detected': False},
               {'fault': 'sensor stall (elbow)', 't_s': 400.0, 'until_s': 401.5,
                'detected': False}]
    module.detections_from_timeline(timeline, records, faults)
    assert [r['detected'] for r in records] == [True, False, False, True, False]
    assert records[0]['detected_in_bag'] and 'detected_in_bag' not in records[1]


def test_a_rejection_by_a_restarted_node_counts_as_detected():
    """A wrong-frame wrench at 100 s that the observer, restarted at 99.8 s, rejected: its
    first report after the restart already says 3 (it counted from 0; the old incarnation
    had said 48). One at 200 s that nobody rejected."""
    module = bench()
    timeline = module.Timeline()
    for t, value in ((99.0, 48), (100.9, 3), (150.0, 3), (201.0, 3), (202.0, 3)):
        timeline.add(t, 'momentum_observer: observer', {'rejected_wrenches': str(value)})
    faults = [{'name': 'wrong-frame wrench', 'detect': ('counter', 'rejected_wrenches')}]
    records = [{'fault': 'wrong-frame wrench', 't_s': 100.0, 'until_s': 101.5, 'detected': False},
               {'fault': 'wrong-frame wrench', 't_s': 200.0, 'until_s': 201.5, 'detected': False}]
    module.detections_from_timeline(timeline, records, faults)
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
