"""Validation of the plant core against the closed-form figures of the thesis (ch. 3, 5, 6.4).

Tolerances are stated per test; each compares the simulation with a value computed here
from the parameters, not with a number copied from a run.
"""
import math

import numpy as np
import pytest

from parkact_common.params_io import ParameterError
from parkact_controller.params import load_controller_params
from parkact_plant.params import load_plant_params
from parkact_plant.plant import Fault, Plant

HOLD_ROTOR = {"runners": {"friction_static_nm": 100.0}}   # rotor held by stiction


def motor_bench(**extra):
    """The motor alone on the drive runner, with a long screw: the thesis's no-load test."""
    over = {"load": {"gearbox": "none"},
            "transmission": {"drive_runner_min_m": -1.0, "drive_runner_max_m": 5.0},
            "position_sensor": {"zero_offset_m": -1.0, "stroke_m": 6.5}}
    for k, v in extra.items():
        over[k] = v
    return load_plant_params(overrides=over)


def test_no_load_speed_matches_closed_form_within_3_percent():
    p = motor_bench()
    plant = Plant(p)
    for _ in range(600):
        out = plant.step(1e-3, 12.0)
    m, t_dyn = p.motor, p.runners.friction_dynamic_nm
    # V = R i + kv w,  kt (i - i0) = beta w + T_dyn  ->  w = (V - R (i0 + T_dyn/kt)) / (kv + R beta / kt)
    kt = m.torque_constant_nm_per_a
    w_closed = (12.0 - m.resistance_ohm * (m.no_load_current_a + t_dyn / kt)) / (kt + m.resistance_ohm * m.viscous_nm_s_per_rad / kt)
    w = out.truth.motor_speed_rad_s
    assert w == pytest.approx(w_closed, rel=0.03)
    rpm = w * 60 / (2 * math.pi)
    assert 8500 < rpm < 9000       # thesis: ~8840 rpm with the chosen set, datasheet 9000


def test_electrical_time_constant_and_stall_current_from_held_rotor_step():
    p = load_plant_params(overrides=HOLD_ROTOR)
    plant = Plant(p)
    dt = 2e-6
    ts, cur = [], []
    for k in range(1000):
        out = plant.step(dt, 12.0)
        ts.append((k + 1) * dt)
        cur.append(abs(out.truth.motor_current_a))
    cur = np.array(cur)
    stall = 12.0 / p.motor.resistance_ohm
    assert cur[-1] == pytest.approx(stall, rel=0.01)
    t63 = np.interp(0.632 * cur[-1], cur, ts)
    assert t63 == pytest.approx(p.motor.tau_electrical_s, rel=0.03)


def test_mechanical_time_constant_from_speed_step():
    p = motor_bench()
    plant = Plant(p)
    dt = 1e-4
    ws = [plant.step(dt, 12.0).truth.motor_speed_rad_s for _ in range(4000)]
    ws = np.array(ws)
    t63 = np.interp(0.632 * ws[-1], ws, dt * np.arange(1, len(ws) + 1))
    # the slow pole of the second-order motor (eq. 3.6): tau_m + tau_a to first order
    assert t63 == pytest.approx(p.motor.tau_mechanical_s + p.motor.tau_electrical_s, rel=0.05)


def test_steady_current_under_constant_runner_force():
    force_n = 40.0
    table = {"type": "force_position", "increasing_position_m": [0.0, 1.0], "increasing_force_n": [force_n, force_n],
             "decreasing_position_m": [0.0, 1.0], "decreasing_force_n": [force_n, force_n]}
    p = load_plant_params(overrides={"load": {"gearbox": "flat"}, "gearboxes": {"flat": table},
                                     "initial": {"spring_loaded": True}})
    plant = Plant(p)
    for _ in range(250):            # ~7 mm at 3 V: the current settled after ~7 tau_m
        out = plant.step(1e-3, 3.0)
    tr_ = out.truth
    assert tr_.latched and 0 < tr_.cable_position_m < p.transmission.drive_runner_max_m
    m, t = p.motor, p.transmission
    kt = m.torque_constant_nm_per_a
    c = t.drive_coefficient_m
    friction_nm = p.runners.friction_dynamic_nm + m.viscous_nm_s_per_rad * tr_.motor_speed_rad_s
    expected = (c * (force_n + p.runners.cable_friction_dynamic_n) + friction_nm) / kt + m.no_load_current_a
    assert tr_.motor_current_a == pytest.approx(expected, rel=0.01)


def load_spring(plant, volts=-12.0, limit_s=1.0):
    currents = []
    for _ in range(int(limit_s / 1e-3)):
        out = plant.step(1e-3, volts)
        if out.truth.latched:
            return out, currents
        currents.append(abs(out.truth.motor_current_a))
    return out, currents


def test_spring_loading_at_full_voltage_ends_above_rating_and_latches():
    p = load_plant_params()
    plant = Plant(p)
    out, currents = load_spring(plant)
    assert out.truth.latched
    assert out.truth.drive_runner_position_m == pytest.approx(0.0, abs=1e-6)
    assert out.truth.cable_position_m == 0.0
    assert currents[-1] > load_controller_params().supervisor.rated_current_a          # thesis 6.4: above the 8 A rating
    # the compression force at the end: k (x0 + s_load)
    assert out.truth.spring_force_n == pytest.approx(p.spring.force_n(p.spring.loading_stroke_m))


def test_latch_holds_only_with_the_magnet_powered():
    p = load_plant_params()
    plant = Plant(p)
    plant.magnet_powered = False
    out, _ = load_spring(plant, limit_s=0.4)
    assert not out.truth.latched
    assert out.truth.drive_runner_position_m == pytest.approx(0.0, abs=1e-6)   # fully compressed
    for _ in range(300):                                                       # let go
        out = plant.step(1e-3, 0.0, enable=False)
    assert out.truth.spring_compression_m == 0.0
    assert out.truth.drive_runner_position_m >= p.spring.loading_stroke_m


def test_power_loss_returns_cable_to_p_back_driving_the_motor():
    p = load_plant_params(overrides={"initial": {"spring_loaded": True, "cable_position_m": 12e-3}})
    plant = Plant(p)
    plant.step(1e-3, 0.0, enable=False)
    plant.inject(Fault.POWER_LOSS)
    dt = 1e-4
    delay_steps = int(round(p.latch.release_delay_s / dt))
    for _ in range(delay_steps):
        out = plant.step(dt, 12.0)           # a command no longer reaches the motor
        assert out.truth.motor_current_a == 0.0 or not out.truth.bridge_enabled
    assert out.truth.latched is False        # the magnet lets go after its release delay
    w0 = out.truth.motor_speed_rad_s
    out = plant.step(dt, 12.0)
    accel = (out.truth.motor_speed_rad_s - w0) / dt
    t = p.transmission
    f = p.spring.force_n(p.spring.loading_stroke_m)
    j = plant._j_split
    # turning, the unpowered motor still has its bearing friction kt i0 and the runner's T_dyn
    friction = p.runners.friction_dynamic_nm + p.motor.torque_constant_nm_per_a * p.motor.no_load_current_a
    back = (t.backdrive_coefficient_m * f - friction) / j
    forward = (t.ratio_m_per_rad / t.efficiency * f - friction) / j
    assert accel == pytest.approx(back, rel=0.05)            # eta applied, not 1/eta
    assert accel < 0.5 * forward
    for _ in range(100):
        out = plant.step(dt, 12.0)
    assert out.truth.cable_position_m == 0.0                 # the light cable runner is back in 10 ms
    for _ in range(400):
        out = plant.step(1e-3, 12.0)                         # the back-driven motor takes ~0.2 s
    assert out.truth.cable_position_m == 0.0
    assert out.truth.motor_current_a == 0.0
    assert out.truth.drive_runner_position_m > p.spring.loading_stroke_m


def test_switching_mean_current_matches_averaged_mode():
    means = {}
    for mode in ("averaged", "switching"):
        plant = Plant(motor_bench(), pwm_mode=mode)
        for _ in range(300):
            plant.step(1e-3, 6.0)
        samples = [plant.step(1e-5, 6.0).truth.motor_current_a for _ in range(2000)]
        means[mode] = float(np.mean(samples))
    assert means["switching"] == pytest.approx(means["averaged"], rel=0.02)


def test_switching_ripple_matches_v_d_1_minus_d_over_l_f():
    p = load_plant_params(overrides={**HOLD_ROTOR, "bridge": {"switching_substeps_per_period": 50}})
    plant = Plant(p, pwm_mode="switching")
    duty = 0.5
    v = duty * p.bridge.supply_voltage_v
    for _ in range(30):
        plant.step(1e-3, v)                                   # settle, many tau_a
    period = 1.0 / p.bridge.pwm_frequency_hz
    n = 50
    samples = [plant.step(period / n, v).truth.motor_current_a for _ in range(5 * n)]
    ripple = max(samples) - min(samples)
    expected = p.bridge.supply_voltage_v * duty * (1 - duty) / (p.motor.inductance_h * p.bridge.pwm_frequency_hz)
    assert ripple == pytest.approx(expected, rel=0.10)


def test_energy_balance_over_a_full_cycle():
    p = load_plant_params(overrides={"bridge": {"averaged_substep_s": 5e-6}})
    plant = Plant(p)
    schedule = [(-12.0, 0.2), (0.0, 0.05), (12.0, 0.09), (0.0, 0.1), (-12.0, 0.09), (0.0, 0.1)]
    for volts, dur in schedule:
        for _ in range(int(round(dur / 1e-3))):
            plant.step(1e-3, volts)
    plant.inject(Fault.POWER_LOSS)
    for _ in range(200):
        plant.step(1e-3, 0.0, enable=False)
    e = plant.energy
    assert e.electrical_in_j > 10.0 and e.load_work_j > 0.5
    out = e.copper_j + e.mechanical_loss_j + e.load_work_j + e.stored_j
    assert out == pytest.approx(e.electrical_in_j, rel=0.02)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf"), "12", None])
def test_non_finite_voltage_is_rejected_without_motion(bad):
    plant = Plant(load_plant_params())
    before = plant.state.copy()
    with pytest.raises(ValueError, match="voltage_v"):
        plant.step(1e-3, bad)
    assert np.array_equal(plant.state, before)


@pytest.mark.parametrize("override, name", [
    ({"motor": {"resistance_ohm": -0.7}}, "motor.resistance_ohm"),
    ({"transmission": {"screw_efficiency": 1.2}}, "transmission.screw_efficiency"),
    ({"transmission": {"drive_runner_max_m": 0.035}}, "drive_runner_max_m"),
    ({"motor": {"inductance_h": float("nan")}}, "motor.inductance_h"),
    ({"load": {"gearbox": "nope"}}, "load.gearbox"),
    ({"bridge": {"mode": "analog"}}, "bridge.mode"),
])
def test_invalid_parameters_rejected_with_their_name(override, name):
    with pytest.raises(ParameterError, match=name.replace(".", r"\.")):
        load_plant_params(overrides=override)


def test_test_gearbox_two_chord_stroke():
    p = load_plant_params(files=[], overrides={"load": {"gearbox": "test_rn"}})
    b = 0.05
    assert p.gearbox.stroke_m == pytest.approx(2 * b * math.sin(math.radians(12) / 2))
    # R -> N: T0/b at R, Tmax/b at 2/3 of the angle
    assert p.gearbox.force_n(0.0, +1) == pytest.approx(0.5 / b)
    x_23 = 2 * b * math.sin(math.radians(8) / 2)
    assert p.gearbox.force_n(x_23 - 1e-9, +1) == pytest.approx(2.0 / b, rel=1e-3)
    assert p.gearbox.force_n(x_23 + 1e-9, +1) == pytest.approx(0.5 / b)


def test_sensors_are_seeded_and_quantised():
    a, b = Plant(load_plant_params()), Plant(load_plant_params())
    ra = [a.step(1e-3, -6.0) for _ in range(50)]
    rb = [b.step(1e-3, -6.0) for _ in range(50)]
    assert [r.position_m for r in ra] == [r.position_m for r in rb]
    res = a.params.position_sensor.resolution_m
    counts = (np.array([r.position_m for r in ra]) - a.params.position_sensor.zero_offset_m) / res
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    a.inject(Fault.POSITION_SENSOR_OPEN)
    assert a.step(1e-3, 0.0).position_m == pytest.approx(a.position_sensor.rail_high_m)
    a.inject(Fault.CURRENT_SENSOR_OPEN)
    assert abs(a.step(1e-3, 0.0).current_a) > a.params.current_sensor.range_a


def test_the_kernel_follows_the_independent_solve_ivp_model_within_10_um():
    """The bench cycle (spring loading, P -> not-P, back toward P) through the numba kernel and
    through ``reference.py``'s solve_ivp integration of the same equations."""
    from parkact_plant.reference import ReferenceModel
    from parkact_sim.bench_plant import PERIOD_S, schedule
    p = load_plant_params()
    volts = schedule()
    out = Plant(p).run_schedule(PERIOD_S, volts)
    ref = ReferenceModel(p).simulate(volts, PERIOD_S)
    assert np.abs(out[:, 1] - ref[:, 1]).max() <= 10e-6        # the cable, what the gearbox sees
    assert out[-1, 1] == pytest.approx(ref[-1, 1], abs=10e-6)
