"""A stiff wall (8000 N/m) touched across 100 ms of round trip, in real time (test/link/
contact.py): on the DDS link the delay is remote_sim's own (delay_s 50 ms each way); on the
Zenoh link it is the network's, through the TCP relay (50 ms each way, 2 % of the chunks
stalled 40 ms more) between the leader's link and the router. With the passivity controller
the contact force across Zenoh stays within twice the DDS link's; without it, it exceeds
that (the delayed channel hands the operator energy and the contact rings)."""

import pytest
from contact import run_contact

pytestmark = pytest.mark.realtime  # judged in real time: `make test` runs it alone


def test_passivity_keeps_a_stiff_contact_bounded_across_the_zenoh_link(ros):
    dds = run_contact('dds', passivity=True, delay_ms=50.0)
    zenoh = run_contact('zenoh', passivity=True, delay_ms=50.0, stall_prob=0.02)
    unguarded = run_contact('zenoh', passivity=False, delay_ms=50.0, stall_prob=0.02)
    assert dds['force_max_n'] > 20.0 and dds['samples'] > 500, dds  # it did touch
    assert zenoh['samples'] > 500, zenoh
    bound = 2.0 * dds['force_max_n']
    assert zenoh['force_max_n'] <= bound, (zenoh, dds)
    assert unguarded['force_max_n'] > bound, (unguarded, dds)
