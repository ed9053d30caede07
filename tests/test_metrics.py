"""The one definition of a move's rise, settling time and overshoot (parkact_sim.metrics)."""
import math

import numpy as np
import pytest

from parkact_sim.metrics import overshoot_fraction, rise_time, settle_time


def test_a_ramp_with_an_overshoot_has_the_figures_its_samples_say():
    t = np.arange(0.0, 0.2, 1e-3)
    x = np.clip(t / 0.1, 0.0, 1.0) * 12e-3
    x[120:125] += 0.5e-3                          # 0.5 mm past the target, back by 125 ms
    assert settle_time(t, x, 12e-3, 0.1e-3) == 0.125
    assert overshoot_fraction(x, 0.0, 12e-3) == pytest.approx(0.5e-3 / 12e-3)
    assert rise_time(t, x, 0.0, 12e-3) == pytest.approx(0.08)
    # the same move downward
    assert overshoot_fraction(12e-3 - x, 12e-3, 0.0) == pytest.approx(0.5e-3 / 12e-3)


def test_a_move_still_outside_the_band_at_its_end_has_not_settled():
    t = np.arange(0.0, 0.1, 1e-3)
    assert settle_time(t, t * 0.1, 12e-3, 0.1e-3) == math.inf
    assert overshoot_fraction(t * 0.1, 0.0, 12e-3) == 0.0
    assert settle_time(t, np.full_like(t, 12e-3), 12e-3, 0.1e-3) == 0.0
