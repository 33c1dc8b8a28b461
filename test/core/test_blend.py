"""Bumpless transfer: continuity at the switch, linear fade, then exactly the new source."""

import numpy as np
import pytest

from exo_teleop.core.blend import TorqueBlend


def test_switch_is_continuous_and_fades_linearly():
    blend = TorqueBlend(0.2)
    old = np.array([5.0, -3.0, 0.0, 10.0])
    new = np.array([-5.0, 2.0, 1.0, 0.0])
    dt = 0.001
    for _ in range(5):
        out = blend.step(old, dt).copy()
    np.testing.assert_allclose(out, old)
    blend.switch()
    first = blend.step(new, dt).copy()
    np.testing.assert_allclose(first, old)  # no jump at the switch
    steps = [first]
    for _ in range(300):
        steps.append(blend.step(new, dt).copy())
    jumps = np.abs(np.diff(steps, axis=0)).max()
    # a 10 N m offset over 0.2 s at 1 ms: 0.05 N m per step
    assert jumps == pytest.approx(10.0 * dt / 0.2, rel=1e-6)
    halfway = steps[100]  # 0.1 s after the switch: half the offset left
    np.testing.assert_allclose(halfway, new + 0.5 * (old - new), atol=1e-9)
    np.testing.assert_allclose(steps[-1], new)
    assert not blend.blending


def test_zero_blend_time_switches_at_once():
    blend = TorqueBlend(0.0)
    blend.step(np.ones(4), 0.001)
    blend.switch()
    np.testing.assert_allclose(blend.step(np.zeros(4), 0.001), 0.0)


def test_negative_blend_time_is_refused():
    with pytest.raises(ValueError, match='blend_s'):
        TorqueBlend(-1.0)
