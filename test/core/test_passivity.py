"""Time-domain passivity: bookkeeping by hand, and the delayed wall contact with and without."""

import numpy as np
import pytest

from exo_teleop.core.passivity import LeaderPassivity, PassivityParams, PortEnergy
from exo_teleop.core.teleop_sim import WallCase, run_wall_case


def test_port_energy_books_in_and_out_separately():
    energy = PortEnergy()
    for power in (2.0, -1.0, 3.0, -0.5):
        energy.add(power, 0.1)
    assert energy.e_in == pytest.approx(0.5)
    assert energy.e_out == pytest.approx(0.15)
    assert energy.observed(0.1) == pytest.approx(0.1 - 0.15)


def test_leader_damping_cancels_exactly_the_energy_produced():
    pc = LeaderPassivity(PassivityParams(max_damping=1e6))
    # the channel pushes the leader along its motion (F_L v_l < 0): 0.02 J out, none came in
    f = pc.step([-2.0], [1.0], e_in_remote=0.0, dt=0.01)
    # alpha = 0.02 / (0.01 * 1) = 2: the displayed force gains alpha v and PO is back to 0
    assert pc.alpha == pytest.approx(2.0)
    np.testing.assert_allclose(f, [0.0])
    assert pc.po == pytest.approx(0.0, abs=1e-12)


def test_damping_is_capped_and_the_deficit_carried():
    pc = LeaderPassivity(PassivityParams(max_damping=1.0))
    pc.step([-2.0], [1.0], e_in_remote=0.0, dt=0.01)
    assert pc.alpha == 1.0
    assert pc.po == pytest.approx(-0.01)  # half of the 0.02 J is still owed


@pytest.mark.parametrize('k_e', [2000.0, 5000.0])
def test_delayed_wall_contact_diverges_without_passivity_and_is_bounded_with(k_e):
    case = WallCase(k_e=k_e, delay_s=0.025)  # 50 ms round trip
    off = run_wall_case(case, passivity=False)
    on = run_wall_case(case, passivity=True)
    # without: the channel produces energy (E_channel < -1 J) and the force explodes
    assert off['e_channel'].min() < -1.0
    assert np.abs(off['f_display']).max() > 100.0
    # with: at most 0.1 J produced (sample-time bookkeeping), contact force bounded,
    # the follower stays near the wall and the motion settles after the release at 3 s
    assert on['e_channel'].min() > -0.1
    assert np.abs(on['f_display']).max() < 100.0
    assert on['x_f'].max() < case.push_to_m + 0.01
    late = on['t'] > 5.0
    assert np.ptp(on['x_f'][late]) < 0.005


def test_free_motion_never_triggers_the_controllers():
    out = run_wall_case(WallCase(wall_m=10.0), passivity=True)
    assert not out['alpha'].any() and not out['beta'].any()


def test_one_port_at_the_leader_alone_keeps_the_delayed_contact_bounded():
    """What the bridge can do with any remote robot: observe only its own port."""
    case = WallCase(k_e=5000.0, delay_s=0.025)
    out = run_wall_case(case, passivity='one_port')
    assert np.abs(out['f_display']).max() < 100.0
    assert out['x_f'].max() < case.push_to_m + 0.01
    assert np.ptp(out['x_f'][out['t'] > 5.0]) < 0.005
