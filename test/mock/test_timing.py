"""GapMeter: the longest time between two events, whole run and per window."""

from exo_teleop.mock.timing import GapMeter


def test_gaps_are_the_longest_intervals_whole_run_and_per_window():
    meter = GapMeter()
    for t in (10.000, 10.001, 10.002, 10.150, 10.151):  # one 148 ms stall
        meter.note(t)
    assert abs(meter.max_s - 0.148) < 1e-9
    assert abs(meter.take_window() - 0.148) < 1e-9
    assert meter.take_window() == 0.0  # nothing noted since
    assert abs(meter.note(10.161) - 0.010) < 1e-9  # note() returns the gap it ends, and the
    # gap across the window boundary counts in the new window
    assert abs(meter.take_window() - 0.010) < 1e-9
    assert abs(meter.max_s - 0.148) < 1e-9


def test_one_event_is_no_gap():
    meter = GapMeter(clock=lambda: 5.0)
    assert meter.note() == 0.0
    assert meter.max_s == 0.0 and meter.take_window() == 0.0
