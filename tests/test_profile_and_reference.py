"""The shift reference generator and the time-optimal yardstick."""
import numpy as np
import pytest

from parkact_common.codes import Gear
from parkact_controller.params import load_controller_params
from parkact_controller.profile import TrapezoidalProfile
from parkact_plant.params import load_plant_params
from parkact_sim.control_metrics import bang_bang_time, shift_metrics


@pytest.mark.parametrize("start, target, d_max", [(0.0, 12e-3, 3.0), (12e-3, 0.0, 3.0), (0.0, 1e-3, 3.0),
                                                   (0.0, 12e-3, 1.5), (12e-3, 0.0, 1.5), (0.0, 1e-3, 1.5)])
def test_profile_respects_its_limits_and_ends_at_the_target(start, target, d_max):
    v_max, a_max, dt = 0.12, 3.0, 1e-4
    prof = TrapezoidalProfile(start, target, 0.0, v_max, a_max, d_max)
    t = np.arange(0.0, prof.duration_s + 0.01, dt)
    x = np.array([prof.position(tk) for tk in t])
    v = np.diff(x) / dt
    speed = np.abs(v)
    dv = np.diff(speed) / dt
    assert x[0] == start and x[-1] == target
    assert speed.max() <= v_max * (1 + 1e-6)
    assert dv.max() <= a_max * (1 + 1e-3) and -dv.min() <= d_max * (1 + 1e-3)   # speeding up / braking
    assert np.all(np.sign(target - start) * np.diff(x) >= -1e-15)        # monotonic, no overshoot
    # minimum time under the limits
    d = abs(target - start)
    if v_max ** 2 * (0.5 / a_max + 0.5 / d_max) >= d:
        v_peak = np.sqrt(2 * d * a_max * d_max / (a_max + d_max))
        expected = v_peak / a_max + v_peak / d_max
    else:
        expected = d / v_max + v_max / (2 * a_max) + v_max / (2 * d_max)
    assert prof.duration_s == pytest.approx(expected)


def test_profile_waits_for_a_lagging_actuator():
    prof = TrapezoidalProfile(0.0, 12e-3, 0.0, 0.12, 3.0)
    for _ in range(500):                      # the actuator is held at 0 for 0.5 s
        sp = prof.advance(1e-3, 0.0, 1e-3)
    assert 0.0 < sp <= 1e-3 + 0.12 * 1e-3     # waits at the lag limit (plus one period of motion)
    for k in range(400):                      # released: it follows the reference
        sp = prof.advance(1e-3, sp, 1e-3)
    assert sp == 12e-3


def test_bang_bang_is_the_floor_and_the_pi_meets_overshoot_and_error_specs():
    p, c = load_plant_params(), load_controller_params()
    bb = bang_bang_time(p, 0.0, 12e-3, c.supply_voltage_v)
    # model.md: ~95 ms at full voltage *without* braking; stopping on the target costs more
    assert 0.095 < bb < 0.14
    m = shift_metrics(p, c, Gear.NOT_P)
    assert m.reached and m.settle_s > bb
    assert m.overshoot_frac <= 0.02 and abs(m.final_error_m) <= 50e-6


def test_the_current_limited_time_optimal_is_slower_where_the_limit_binds_and_stays_within_it():
    """Out of P at 16 V on a cold motor the unlimited bang-bang draws far beyond the
    controller's limit; within it the same move takes longer. At 9 V on a hot motor the
    limit never binds: the two agree."""
    from parkact_sim.control_metrics import _bang_bang_rest
    c = load_controller_params()
    limit_a = c.current_limit_a
    cold = load_plant_params(overrides={"thermal": {"ambient_c": -40.0}})
    hot = load_plant_params(overrides={"thermal": {"ambient_c": 85.0}})
    free = bang_bang_time(cold, 0.0, 12e-3, 16.0)
    limited = bang_bang_time(cold, 0.0, 12e-3, 16.0, current_limit_a=limit_a)
    assert limited > 1.05 * free
    assert bang_bang_time(hot, 0.0, 12e-3, 9.0, current_limit_a=limit_a) == pytest.approx(
        bang_bang_time(hot, 0.0, 12e-3, 9.0), rel=0.01)
    # the armature current of a run switched near where it stops on the target
    free_peak_a = _bang_bang_rest(cold, 0.0, 12e-3, 0.06, 1e-4, 16.0)[2]
    limited_peak_a = _bang_bang_rest(cold, 0.0, 12e-3, 0.06, 1e-4, 16.0, limit_a)[2]
    assert free_peak_a > 1.4 * limit_a and limited_peak_a <= 1.1 * limit_a
