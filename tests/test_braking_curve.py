"""The braking curve out of P and the armature estimate it runs on (parkact_controller,
no ROS): the law's model, the estimator's convergence, and the closed loop across the range."""
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from parkact_common.codes import Gear
from parkact_common.params_io import ParameterError
from parkact_controller.actuator import ActuatorController
from parkact_controller.armature_estimate import ArmatureEstimator
from parkact_controller.braking_curve import braking_speed_m_s, stopping_distance_m
from parkact_controller.params import load_controller_params
from parkact_plant.params import load_plant_params
from parkact_sim.control_metrics import bang_bang_time, shift_metrics

ACCEL_PER_A = 0.85 * 58.33 / 159.0


@given(v=st.floats(0.0, 0.4), supply=st.floats(6.0, 18.0), r=st.floats(0.3, 2.0), ke=st.floats(40.0, 75.0))
@settings(max_examples=200, deadline=None)
def test_the_braking_speed_inverts_the_stopping_distance(v, supply, r, ke):
    d = stopping_distance_m(v, supply, r, 16.0, ke, ACCEL_PER_A)
    assert braking_speed_m_s(d, supply, r, 16.0, ke, ACCEL_PER_A) == pytest.approx(v, abs=1e-6)


@pytest.mark.parametrize("supply, r", [(16.0, 0.53), (12.0, 0.7), (9.0, 1.38)])
def test_the_stopping_distance_is_the_braking_model_integrated(supply, r):
    """dv/dt = -c min(I_lim, (V_s + k_e v) / R) from 0.2 m/s, integrated in small steps."""
    ke, limit = 58.33, 16.0
    v, x, dt = 0.2, 0.0, 1e-6
    while v > 0.0:
        a = ACCEL_PER_A * min(limit, (supply + ke * v) / r)
        x += v * dt
        v -= a * dt
    assert stopping_distance_m(0.2, supply, r, limit, ke, ACCEL_PER_A) == pytest.approx(x, rel=1e-3)


def _drive(est, r_ohm, l_h, ke, n=400, noise_a=0.02, seed=1):
    """A shift's acceleration at full voltage on the model u = R i + L di/dt + k_e v, sampled
    each millisecond with current noise, the runner's speed rising as the current falls."""
    rng = random.Random(seed)
    dt, i, v, x, u = 1e-3, 0.0, 0.0, 0.0, 12.0
    sub = 100
    est.observe(0.0, x, i, None)
    for k in range(1, n + 1):
        u = 12.0 if k < n // 2 else -6.0
        for _ in range(sub):                      # the armature and a first-order mechanism
            di = (u - r_ohm * i - ke * v) / l_h
            i += di * dt / sub
            v += (0.37 * i - 3.0 * v) * dt / sub
            x += v * dt / sub
        est.observe(k * dt, x, i + rng.gauss(0.0, noise_a), u)


@pytest.mark.parametrize("r_ohm, l_h, ke", [(0.53, 1.84e-4, 65.5), (1.38, 5.2e-3, 50.9), (0.7, 1.84e-4, 58.5)])
def test_the_estimator_finds_the_armature_from_the_chosen_sets_prior(r_ohm, l_h, ke):
    est = ArmatureEstimator(load_controller_params().estimator)
    _drive(est, r_ohm, l_h, ke)
    assert est.resistance_ohm == pytest.approx(r_ohm, rel=0.03)
    assert est.back_emf_v_s_per_m == pytest.approx(ke, rel=0.03)
    assert est.inductance_h == pytest.approx(l_h, rel=0.3, abs=2e-4)


def test_a_period_the_equation_does_not_describe_moves_a_settled_estimate_little():
    """The runner struck a stop: it all but stands (a count a period) and the current jumps
    (9 V the equation does not explain, twice). Gated at 3 sigma the settled estimate moves a
    fraction of what an ungated filter does, and stays within 5 %. (A reading that does not
    change at all teaches nothing: the next test.)"""
    moved = {}
    for gate in (3.0, 1e9):
        p = load_controller_params(overrides={"braking_curve": {"estimator": {"gate_sigma": gate}}}).estimator
        est = ArmatureEstimator(p)
        _drive(est, 0.7, 1.84e-4, 58.5)
        before = est.resistance_ohm
        x_m = est._last[1]
        est.observe(0.401, x_m + 7.3e-6, 30.0, 12.0)
        est.observe(0.402, x_m + 14.6e-6, 30.0, 12.0)
        moved[gate] = abs(est.resistance_ohm / before - 1.0)
    assert moved[3.0] < 0.05 and moved[3.0] < moved[1e9] / 3, moved


def test_an_open_bridge_or_no_current_teaches_nothing():
    est = ArmatureEstimator(load_controller_params().estimator)
    for k in range(100):                          # bridge open: the terminal voltage is not known
        est.observe(k * 1e-3, k * 1e-5, 5.0, None)
    est.observe(0.1, None, None, None)
    for k in range(100, 200):                     # 0.2 A: below what a period must carry to count
        est.observe(k * 1e-3, 0.0, 0.2, 3.0)
    assert est.updates == 0 and est.resistance_ohm == load_controller_params().estimator.resistance_ohm


def test_a_reading_that_does_not_change_teaches_nothing():
    # a stalled motor, or a stuck pot under a turning one: u/i would pass for R and hide the
    # stuck pot from the supervisor's rule, which reads this estimate
    est = ArmatureEstimator(load_controller_params().estimator)
    for k in range(200):
        est.observe(k * 1e-3, 5.0e-3, 6.0, 12.0)      # 12 V, 6 A, the reading frozen: "R = 2 ohm"
    assert est.updates == 0 and est.resistance_ohm == load_controller_params().estimator.resistance_ohm


def test_the_stuck_sensor_rule_reads_a_stall_by_the_resistance_it_is_given():
    # the warm filtered set stalled against the spring: 12 V, 7.5 A (R = 1.6 ohm): below 0.6 V/R
    # for the chosen set's 0.7 ohm (at the supervisor's assumed 85 degC winding: 0.88 ohm), so
    # read as a turning motor over a frozen pot, unless the supervisor knows the armature's R
    from parkact_controller.supervisor import Supervisor
    from parkact_common.codes import FaultBit
    sp = load_controller_params().supervisor

    def run(resistance_ohm):
        sup = Supervisor(sp)
        for k in range(20):
            t = k * 1e-3
            sup.check(t, 5.0e-3, t, 7.5, t, 12.0, True, False, 1e-3, 12.0, resistance_ohm=resistance_ohm)
        return sup.faults
    assert run(1.6) == FaultBit.NONE
    assert run(0.7) & FaultBit.POSITION_SENSOR
    assert run(None) & FaultBit.POSITION_SENSOR      # no estimate: the configured R at the winding


@pytest.mark.parametrize("preset, supply_v, ambient_c", [("", 12.0, 20.0), ("presets/motor_filtered_test.yaml", 9.0, 85.0),
                                                         ("", 16.0, 85.0), ("presets/motor_filtered_test.yaml", 12.0, 20.0),
                                                         # the corners that missed: the margin (chosen), the current loop (filtered)
                                                         ("", 16.0, -40.0), ("presets/motor_filtered_test.yaml", 16.0, -40.0)])
def test_out_of_p_on_the_braking_curve_across_the_range(preset, supply_v, ambient_c):
    """Out of P the controller learns the motor on its way and brakes on its curve: within
    1.25 x the time-optimal move on the same plant and supply (1.15 x at the nominal point),
    overshoot within 2 % and the final error within 50 um; the estimate ends within 5 % of the
    plant's resistance and back-emf constant."""
    from parkact_common.config import config_path
    cp = load_controller_params()
    assert cp.laws["p_to_not_p"] == "braking_curve"
    pp = load_plant_params(files=[config_path(preset)] if preset else [], overrides={"thermal": {"ambient_c": ambient_c}})
    m = shift_metrics(pp, cp, Gear.NOT_P, supply_v=supply_v)
    bb = bang_bang_time(pp, cp.p_m, cp.not_p_m, supply_v)
    nominal = supply_v == 12.0 and ambient_c == 20.0
    assert m.reached and m.settle_s <= (1.15 if nominal else 1.25) * bb, (m, bb)
    assert m.overshoot_frac <= 0.02 and abs(m.final_error_m) <= 50e-6, m


@pytest.mark.parametrize("preset, ambient_c", [("", 85.0), ("presets/motor_filtered_test.yaml", -20.0)])
def test_the_estimate_after_spring_loading_and_a_shift_matches_the_plant(preset, ambient_c):
    from parkact_common.config import config_path
    from parkact_plant.plant import Plant
    from parkact_sim.closed_loop import ClosedLoop, ready_in
    pp = load_plant_params(files=[config_path(preset)] if preset else [], overrides={"thermal": {"ambient_c": ambient_c}})
    plant = Plant(pp)
    loop = ClosedLoop(plant, ActuatorController(load_controller_params()))
    loop.run(1.0, until=ready_in(Gear.P))
    loop.controller.request(Gear.NOT_P, loop.t_s)
    assert "braking curve" in loop.controller.status.message
    loop.run(1.0, until=ready_in(Gear.NOT_P))
    assert ready_in(Gear.NOT_P)(loop), loop.controller.status
    r_ohm, kt = plant.armature
    est = loop.controller.armature
    assert est.resistance_ohm == pytest.approx(r_ohm, rel=0.05)
    assert est.back_emf_v_s_per_m == pytest.approx(kt / pp.transmission.ratio_m_per_rad, rel=0.05)


def test_the_current_loop_acts_on_the_current_error_in_proportion_to_the_inductance():
    from parkact_controller.braking_curve import BrakingCurve
    bc = load_controller_params().braking_curve
    curve = BrakingCurve(bc)
    args = (3e-3, 0.1, 12.0, 1.1)                    # 3 mm to go at 0.1 m/s, 12 V, 1.1 ohm
    for l_h in (1.84e-4, 5.2e-3):
        speed_only = curve.voltage(*args, l_h, 16.0, 58.3)
        v_cmd = curve.speed_command_m_s(*args, l_h, 16.0, 58.3)
        i_cmd = (58.3 + bc.speed_gain_v_s_per_m) * (v_cmd - 0.1) / 1.1
        for i in (i_cmd, i_cmd - 2.0, i_cmd + 2.0):
            expected = speed_only + l_h / bc.current_loop_time_constant_s * (i_cmd - i)
            assert curve.voltage(*args, l_h, 16.0, 58.3, current_a=i) == pytest.approx(expected)
    # 2 A short of its command: 0.06 V more for the chosen set, 1.7 V for the 5.2 mH set
    assert 5.2e-3 / bc.current_loop_time_constant_s * 2.0 > 1.5 > 20 * 1.84e-4 / bc.current_loop_time_constant_s * 2.0
    with pytest.raises(ParameterError, match="current_loop_time_constant_s"):
        load_controller_params(overrides={"braking_curve": {"current_loop_time_constant_s": 1e-3}})


def test_the_margin_falls_with_the_windings_time_constant_and_never_below_a_tenth():
    bc = load_controller_params().braking_curve
    chosen, filtered = bc.margin_at(1.84e-4 / 0.7), bc.margin_at(5.2e-3 / 1.1)
    assert 0.85 < filtered < chosen <= bc.margin
    # the estimator allows L up to 10 mH and R down to 0.3 ohm: 33 ms
    with pytest.raises(ParameterError, match="slowest winding"):
        load_controller_params(overrides={"braking_curve": {"margin_drop_per_ms_l_over_r": 0.03}})


def test_the_laws_are_checked():
    with pytest.raises(ParameterError, match="no move class p_to_q"):
        load_controller_params(overrides={"laws": {"p_to_q": "pid"}})
    with pytest.raises(ParameterError, match="spring_loading"):
        load_controller_params(overrides={"laws": {"spring_loading": "braking_curve"}})
    with pytest.raises(ParameterError, match="laws.not_p_to_p"):
        load_controller_params(overrides={"laws": {"not_p_to_p": "bang_bang"}})
    with pytest.raises(ParameterError, match="min < max"):
        load_controller_params(overrides={"braking_curve": {"estimator": {"resistance_min_ohm": 3.0}}})
    with pytest.raises(ParameterError, match="current_limit.resistance_ohm.*estimator's range"):
        load_controller_params(overrides={"current_limit": {"resistance_ohm": 2.5}})


def test_a_new_prior_restarts_the_estimate_and_other_changes_keep_it():
    cp = load_controller_params()
    ctl = ActuatorController(cp)
    _drive(ctl.armature, 1.1, 5.2e-3, 58.5)
    learnt = ctl.armature.resistance_ohm
    ctl.retune(load_controller_params(overrides={"braking_curve": {"margin": 0.8}}))
    assert ctl.armature.resistance_ohm == learnt
    ctl.retune(load_controller_params(overrides={"braking_curve": {"estimator": {"noise_v": 0.4}}}))
    assert ctl.armature.updates == 0 and ctl.armature.resistance_ohm == cp.estimator.resistance_ohm
