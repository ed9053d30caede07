"""The simulation's clocks without ROS: a paced lockstep never runs ahead of the wall clock and
slips (says so) rather than racing after a long stall; a free-running plant that lost periods
integrates them, so its state and its stamps agree."""
import math

import pytest

from parkact_common.pacing import Pacer
from parkact_plant.driver import PlantDriver
from parkact_plant.params import load_plant_node_params, load_plant_params
from parkact_plant.plant import Plant

PERIOD_S = load_plant_node_params().control_period_s


class FakeWall:
    """A wall clock that moves only when slept on or told to (a stall)."""

    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t

    def sleep(self, s):
        assert s > 0.0
        self.t += s


def test_paced_samples_go_out_at_their_wall_time_and_never_early():
    wall = FakeWall()
    pacer = Pacer(2.0, 0.05, clock=wall, sleep=wall.sleep)
    t0 = wall()
    for k in range(1001):
        pacer.wait(k * PERIOD_S)
        assert wall() >= t0 + k * PERIOD_S / 2.0 - 1e-12
        wall.t += 1e-4                 # the step and the exchange take a little
    assert pacer.achieved_factor() == pytest.approx(2.0, rel=0.01)
    assert pacer.slips == 0


def test_a_short_stall_is_caught_up_and_a_long_one_is_a_counted_slip():
    wall = FakeWall()
    pacer = Pacer(1.0, 0.05, clock=wall, sleep=wall.sleep)
    k = 0
    for k in range(100):
        pacer.wait(k * PERIOD_S)
    wall.t += 0.03                     # a 30 ms stall: the next samples go at once until on time
    for k in range(100, 200):
        pacer.wait(k * PERIOD_S)
    assert pacer.slips == 0
    assert pacer.achieved_factor() == pytest.approx(1.0, rel=1e-6)
    wall.t += 0.5                      # 0.5 s: no 0.5 s burst at full speed; the schedule restarts
    pacer.wait(200 * PERIOD_S)
    assert pacer.slips == 1 and pacer.slipped_s == pytest.approx(0.5, abs=2 * PERIOD_S)
    before = wall()
    pacer.wait(201 * PERIOD_S)
    assert wall() - before == pytest.approx(PERIOD_S)


def test_unpaced_never_sleeps_and_a_bad_factor_is_refused():
    wall = FakeWall()
    pacer = Pacer(0.0, 0.05, clock=wall, sleep=wall.sleep)
    for k in range(10):
        assert pacer.wait(k * PERIOD_S) == 0.0
    assert not pacer.paced and math.isnan(pacer.achieved_factor())
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="real_time_factor"):
            pacer.set_factor(bad)


def test_a_new_factor_takes_effect_from_the_next_sample():
    wall = FakeWall()
    pacer = Pacer(1.0, 0.05, clock=wall, sleep=wall.sleep)
    for k in range(10):
        pacer.wait(k * PERIOD_S)
    pacer.set_factor(0.5)
    t = wall()
    for k in range(10, 20):
        pacer.wait(k * PERIOD_S)
    assert wall() - t == pytest.approx(9 * PERIOD_S / 0.5)


def _driver():
    node = load_plant_node_params()
    return PlantDriver(Plant(load_plant_params(overrides={"initial": {"spring_loaded": True}})), node.watchdog)


def test_periods_lost_by_a_free_running_loop_are_integrated_with_the_held_command():
    stepped, caught = _driver(), _driver()
    start_m = caught.plant.truth.cable_position_m
    for d in (stepped, caught):
        d.command(6.0, True)
        d.advance(PERIOD_S)
    lost = int(round(0.015 / PERIOD_S))     # shorter than the command watchdog: the motor still runs
    for _ in range(lost):
        stepped.advance(PERIOD_S)
    caught.catch_up(lost, PERIOD_S)
    assert caught.t_s == pytest.approx(stepped.t_s) and caught.t_s == pytest.approx((lost + 1) * PERIOD_S)
    a, b = stepped.plant.truth, caught.plant.truth
    assert b.drive_runner_position_m == a.drive_runner_position_m
    assert b.cable_position_m == a.cable_position_m and b.cable_position_m - start_m > 1e-4     # it moved
    assert b.motor_current_a == a.motor_current_a


def test_a_gap_longer_than_the_command_watchdog_brakes_within_it_as_the_mcu_would():
    d = _driver()
    d.command(6.0, True)
    d.advance(PERIOD_S)
    events = d.catch_up(int(round(0.3 / PERIOD_S)), PERIOD_S)
    assert any(e.kind == "watchdog" for e in events), events
    trip = next(e for e in events if e.kind == "watchdog")
    assert trip.t_s <= PERIOD_S + d.watchdog.command_timeout_s + 1.5 * PERIOD_S
    assert not d.plant.truth.bridge_enabled           # braked, then opened: off after 0.3 s
    assert abs(d.plant.truth.motor_speed_rad_s) < 1.0
