"""bench_teleop's p99 gap to the DDS link, on made-up round trips whose p99s are known."""

import importlib
import sys

import numpy as np
from repo_paths import REPO

sys.path.insert(0, str(REPO / 'bench'))
bench_teleop = importlib.import_module('bench_teleop')


def rounds(rng, shift_ms: float, n_rounds: int = 5, per_round: int = 400) -> list:
    """Round trips [ms] of n_rounds rounds, each round on a host of its own speed (the same
    for every link of that round), plus shift_ms."""
    speeds = np.linspace(1.0, 2.0, n_rounds)
    return [speed * rng.exponential(2.0, per_round) + 3.0 + shift_ms for speed in speeds]


def test_a_link_5_ms_slower_is_5_ms_above_and_its_interval_excludes_zero():
    data = np.random.default_rng(1)
    dds, slower = rounds(data, 0.0), rounds(data, 5.0)
    gap = bench_teleop.p99_gap(slower, dds, np.random.default_rng(2), reps=500)
    pooled = [np.percentile(np.concatenate(r), 99) for r in (slower, dds)]
    assert gap['ms'] == pooled[0] - pooled[1]  # the point estimate is the plain difference
    assert 3.0 < gap['ms'] < 7.0  # 5 ms, within what 2000 samples' p99 varies by
    assert 0.0 < gap['low_ms'] < gap['ms'] < gap['high_ms']
    assert bench_teleop.gap_text({'p99_minus_dds': gap}).startswith('+')


def test_two_alike_links_have_an_interval_around_zero():
    data = np.random.default_rng(3)
    gap = bench_teleop.p99_gap(rounds(data, 0.0), rounds(data, 0.0), np.random.default_rng(4),
                               reps=500)
    assert gap['low_ms'] < 0.0 < gap['high_ms']
    assert bench_teleop.gap_text({}) == '-'


def test_a_contact_with_nothing_back_counts_as_missed_at_the_window():
    contacts = bench_teleop.Contacts()
    contacts.begin(0.0)
    contacts.feedback(0.004)  # 4 ms
    contacts.feedback(0.006)  # a later torque of the same contact: not a round trip
    contacts.begin(0.1)  # nothing back for this one ...
    contacts.begin(0.2)  # ... by the next
    contacts.feedback(0.27)  # 70 ms: late, still measured
    contacts.begin(0.3)
    contacts.feedback(0.45)  # over the window: as long as the bench can tell
    assert contacts.missed == 1
    assert np.allclose(contacts.round_trips_ms(), [4.0, 100.0, 70.0, 100.0])
    row = {'contacts': 4, 'missed': 1}
    assert bench_teleop.contacts_text(row) == '4 (1 missed)'
