"""A stiff wall (8000 N/m) touched across 100 ms of round trip, in real time (test/link/
contact.py), 50 ms each way with 2 % of the messages held 40 ms more (and what follows them):
on the DDS link remote_sim's own (delay_s, stall_prob); on the Zenoh link the network's,
through the TCP relay between the leader's link and the router (2 % of its chunks). With the
passivity controller the contact force across Zenoh stays within twice the DDS link's;
without it, it exceeds that (the delayed channel hands the operator energy and the contact
rings). The contact force compared is the 95th percentile of the follower's force while it
touches: a stall that lands on an impact makes one peak, which the max alone would judge."""

import pytest
from contact import CATCH_UP_S, run_contact
from ros_helpers import judged_on_a_working_host, workload_now_s

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone


ATTEMPTS = 3  # a case the host stalled is measured again, this many times in all
# remote_sim sends its wrench at 1 kHz; the leader's side received 720-820 Hz of it in
# passing runs on a machine 2.2 times slower than when quiet, and 490-500 Hz, on the Zenoh
# path alone, in a CI run at 2.4x whose contact force then doubled: the follower's side
# starved, its plant stepping against old poses
FOLLOWER_HZ = 600.0
# the cases run one after another, tens of seconds apart: on a host whose speed changes
# meanwhile, the ratio of two of them says how the host changed (a CI run at 2.2x: 2.15 times
# the DDS link's, and its rerun passed); a miss on a host slower than
# ros_helpers.WORKING_HOST_SLOWER is skipped with the figures


def measured(link: str, passivity: bool) -> dict:
    """One case, on a run the host did not stall: the plant never more than
    contact.CATCH_UP_S late (a stalled plant pushes on with old feedback), and the
    follower's wrenches arriving at FOLLOWER_HZ at least (a starved follower answers old
    poses); neither says anything about the link. Skips, with the figures, when every
    attempt was stalled."""
    stalled = []
    for _ in range(ATTEMPTS):
        case = run_contact(link, passivity=passivity, delay_ms=50.0, stall_prob=0.02)
        if case['host_stalls'] == 0 and case['wrench_hz'] >= FOLLOWER_HZ:
            return case
        stalled.append((case['host_stalls'], round(case['wrench_hz'])))
    pytest.skip(f'{link} passivity={passivity}: the host stalled each of {ATTEMPTS} runs '
                f'((plant stalls over {CATCH_UP_S * 1e3:.0f} ms, follower wrench Hz): '
                f'{stalled}; at least {FOLLOWER_HZ:.0f} Hz wanted): not judged')


def test_passivity_keeps_a_stiff_contact_bounded_across_the_zenoh_link(ros):
    workload_s = workload_now_s()
    dds = measured('dds', passivity=True)
    zenoh = measured('zenoh', passivity=True)
    unguarded = measured('zenoh', passivity=False)
    # each one touched: the guarded ones for a while (over 0.5 s of 1 kHz samples); the
    # unguarded contact rings and bounces off the wall, so it touches less (over 0.1 s)
    for case, touching in ((dds, 500), (zenoh, 500), (unguarded, 100)):
        assert case['force_max_n'] > 20.0 and case['touching'] > touching, \
            (dds, zenoh, unguarded)
    bound = 2.0 * dds['force_p95_n']

    def check():
        assert zenoh['force_p95_n'] <= bound, (zenoh, dds)
        assert unguarded['force_p95_n'] > bound, (unguarded, dds)
    judged_on_a_working_host(check, 'the delayed contact', before_s=workload_s)
