"""Wall contact through teleop_bridge and remote_sim with a 50 ms round trip (their own
callbacks on a simulated clock, test/nodes/teleop_loop.py): unstable without passivity,
bounded and settling with it. The energy is the one that flows into the leader at the
hand port, computed here from the felt torque and the hand velocity."""

import numpy as np
from teleop_loop import run_loop


def test_delayed_wall_contact_needs_the_passivity_controller(ros, monkeypatch):
    off = run_loop(monkeypatch, passivity=False, delay_s=0.025)
    on = run_loop(monkeypatch, passivity=True, delay_s=0.025)
    after = on['t'] > 3.0  # the hand released at 2.5 s
    # without: the channel hands the operator energy it never got, and the contact rings
    assert off['e_port'].min() < -1.0, off['e_port'].min()
    assert off['force'].max() > 100.0 or np.ptp(off['depth'][after]) > 0.05
    # with: the port never returns more than 0.1 J, the force stays bounded, and the
    # follower comes to rest after the release (the oscillation has decayed)
    assert on['e_port'].min() > -0.1, on['e_port'].min()
    assert on['force'].max() < 100.0, on['force'].max()
    assert np.ptp(on['depth'][after]) < 0.005
    assert on['alpha'].any() and not off['alpha'].any()
