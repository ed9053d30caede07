"""The automotive operating range (issue 18): supply and temperature in the plant core, the
controller at the measured supply, and ``parkact sweep`` on Dask."""
import csv
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from parkact_common.codes import Gear, State
from parkact_controller.actuator import ActuatorController
from parkact_controller.params import load_controller_params
from parkact_plant.params import load_plant_params
from parkact_plant.plant import Plant
from parkact_plant.thermal import WindingThermal, friction_factor, resistance_at, torque_constant_at
from parkact_sim import sweep
from parkact_sim.closed_loop import ClosedLoop, Event, ready_in

HOLD_ROTOR = {"runners": {"friction_static_nm": 100.0, "friction_dynamic_nm": 99.0}}


def _cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "parkact_cli.main", *args], capture_output=True, text=True,
                          timeout=timeout, env=dict(os.environ))


# ---------------------------------------------------------------------------- temperature
def test_copper_and_magnet_laws_at_the_range_ends():
    assert resistance_at(0.7, 85.0, 0.00393) == pytest.approx(0.7 * (1 + 0.00393 * 65))
    assert resistance_at(0.7, -40.0, 0.00393) == pytest.approx(0.7 * (1 - 0.00393 * 60))
    assert torque_constant_at(12.6e-3, 85.0, -0.002) < 12.6e-3 < torque_constant_at(12.6e-3, -40.0, -0.002)
    th = load_plant_params().thermal
    assert friction_factor(th, -40.0) == 2.0 and friction_factor(th, -10.0) == 1.3 and friction_factor(th, 20.0) == 1.0


@pytest.mark.parametrize("ambient_c", [-40.0, 20.0, 85.0])
def test_held_rotor_stall_current_is_the_supply_over_r_at_the_ambient(ambient_c):
    p = load_plant_params(overrides=HOLD_ROTOR | {"thermal": {"ambient_c": ambient_c}})
    plant = Plant(p)
    for _ in range(200):
        out = plant.step(1e-4, 12.0)
    r_t = resistance_at(p.motor.resistance_ohm, ambient_c, p.thermal.copper_alpha_per_k)
    # 20 ms of 17 A warms the lumped winding by a few mK: R(T) at the ambient holds to 0.1 %
    assert abs(out.truth.motor_current_a) == pytest.approx(12.0 / r_t, rel=2e-3)


def test_the_winding_heats_by_its_copper_losses_and_r_follows():
    th = load_plant_params().thermal
    w = WindingThermal(th)
    power_w = 10.0
    for _ in range(100):
        w.heat(power_w * 10.0, 10.0)          # 1000 s, ~3 time constants
    steady = th.ambient_c + power_w * th.winding_resistance_k_per_w
    assert w.temperature_c == pytest.approx(steady - (steady - th.ambient_c) * math.exp(-1000.0 / th.winding_time_constant_s))
    # held rotor for 2 s at 12 V: ~400 W into a 60 J/K winding warms it by kelvins, the current falls with R
    p = load_plant_params(overrides=HOLD_ROTOR)
    plant = Plant(p)
    first = abs(plant.step(1e-3, 12.0).truth.motor_current_a)
    for _ in range(2000):
        last = abs(plant.step(1e-3, 12.0).truth.motor_current_a)
    t_w = plant.winding.temperature_c
    assert t_w > th.ambient_c + 5.0
    assert last == pytest.approx(12.0 / resistance_at(p.motor.resistance_ohm, t_w, th.copper_alpha_per_k), rel=5e-3)
    assert last < first


# ---------------------------------------------------------------------------- supply
def _loop(plant_over=None):
    return ClosedLoop(Plant(load_plant_params(overrides=plant_over)), ActuatorController(load_controller_params()))


def test_a_supply_below_the_nominal_limits_the_command_and_the_shift_still_completes():
    loop = _loop()
    loop.plant.set_supply(9.0)
    loop.run(1.0, until=ready_in(Gear.P))
    assert loop.controller.status.spring_loaded
    loop.controller.request(Gear.NOT_P, loop.t_s)
    tr = loop.run(0.6, until=ready_in(Gear.NOT_P))
    assert loop.controller.status.state == State.READY and loop.controller.status.gear == Gear.NOT_P
    # the PI saturates at the 9 V it measures, not at the nominal 12 V (from the second period:
    # the first answers the 12 V sample the loop took before the supply was set)
    assert np.abs(tr["voltage_cmd"][1:]).max() <= 9.0 + 0.1


def test_a_cranking_dip_keeps_the_latch_and_a_lost_supply_releases_it():
    loop = _loop()
    loop.run(1.0, until=ready_in(Gear.P))
    loop.controller.request(Gear.NOT_P, loop.t_s)
    loop.run(0.6, until=ready_in(Gear.NOT_P))
    t = loop.t_s
    dip_v = 6.0
    assert dip_v > loop.plant.params.latch.magnet_dropout_v
    loop.run(0.3, events=[Event(t + 0.01, "supply", dip_v), Event(t + 0.05, "supply", 12.0)])
    assert loop.plant.truth.latched and loop.plant.truth.cable_position_m > 11e-3      # still in not-P
    loop.run(0.3, events=[Event(loop.t_s + 0.01, "supply", 2.0)])
    assert not loop.plant.truth.latched and loop.plant.truth.cable_position_m < 0.1e-3  # the spring took it to P
    with pytest.raises(ValueError, match="supply voltage"):
        loop.plant.set_supply(float("nan"))
    with pytest.raises(ValueError, match="supply voltage"):
        loop.plant.set_supply(-1.0)
    # one check for all three ways in: a ramp, and a schedule (refused when asked, not when due)
    with pytest.raises(ValueError, match="ramp_s"):
        loop.plant.ramp_supply(12.0, float("inf"))
    with pytest.raises(ValueError, match="supply voltage"):
        loop.driver.schedule_supply(loop.t_s + 1.0, True)


# ---------------------------------------------------------------------------- the sweep core
def test_samples_corners_and_tolerances_are_drawn_as_the_spec_says():
    spec = sweep.load_spec()
    c = sweep.corners(spec)
    assert len(c) == len(spec.motor_sets) * 5
    assert {(s["supply_v"], s["ambient_c"]) for s in c} == {(12.0, 20.0), (9.0, -40.0), (9.0, 85.0), (16.0, -40.0), (16.0, 85.0)}
    a, b = sweep.monte_carlo(spec, 50, seed=3), sweep.monte_carlo(spec, 50, seed=3)
    assert a == b and a != sweep.monte_carlo(spec, 50, seed=4)
    nominal = load_plant_params().raw["motor"]["resistance_ohm"]
    rs = [s["parts"]["motor.resistance_ohm"] for s in a if s["motor_set"] == "chosen"]
    sigma = spec.tolerances["motor.resistance_ohm"].width
    assert rs and all(abs(r / nominal - 1.0) <= 3 * sigma + 1e-12 for r in rs)
    assert all(spec.supply_v[0] <= s["supply_v"] <= spec.supply_v[1] for s in a)


def test_the_nominal_actuator_passes_and_an_impossible_one_fails_with_its_reason():
    spec = sweep.load_spec()
    nominal = next(s for s in sweep.corners(spec) if s["motor_set"] == "chosen")
    row = sweep.evaluate(nominal, spec)
    assert row["failures"] == "", row
    assert 0.1 < row["spring_loading_s"] < 0.4 and 0.08 < row["p_to_not_p_s"] < 0.3 and 0.05 < row["not_p_to_p_s"] < 0.3
    assert 0.0 < row["emergency_return_s"] < spec.emergency_return_s
    assert abs(row["p_to_not_p_error_m"]) <= spec.final_error_m
    weak = dict(nominal, supply_v=5.8, sample=99)        # 8.3 A at a stall: the latch needs 8.4 A
    bad = sweep.evaluate(weak, spec)
    assert bad["failures"].startswith("spring loading") and "beyond the motor" in bad["failures"], bad
    s = sweep.summarize([row, bad], spec)
    assert s["samples"] == 2 and s["failed"] == 1 and s["failures"][0]["sample"] == 99
    assert s["metrics"]["p_to_not_p_s"]["n"] == 1


@pytest.mark.parametrize("frac, latched", [(0.97, False), (1.03, True)])
def test_the_latch_current_is_what_loads_the_spring_and_a_little_less_stalls_short(frac, latched):
    plant = Plant(load_plant_params())
    r_ohm, _ = plant.armature
    volts = -frac * plant.latch_current_a * r_ohm           # toward the latch; stalled, i = V/R
    for _ in range(3000):
        plant.step(1e-3, volts)
    t = plant.truth
    assert t.latched == latched
    if not latched:
        assert t.drive_runner_position_m > 1e-3             # stalled short against the spring


@pytest.mark.parametrize("motor_set, supply_v, ambient_c", [("filtered_test", 12.0, 50.0), ("filtered_test", 10.5, 20.0),
                                                            ("chosen", 9.0, 85.0)])
def test_a_motor_with_little_to_spare_loads_the_spring_without_a_fault(motor_set, supply_v, ambient_c):
    # before: the PI's 3 V at the last 0.16 mm stalled these short of the latch (not latched in
    # 1 s, or 400 ms above the rating), and the warm filtered set's stall against the spring
    # was read as a frozen pot (POSITION_SENSOR)
    spec = sweep.load_spec()
    base = next(s for s in sweep.corners(spec) if s["motor_set"] == motor_set)
    row = sweep.evaluate(dict(base, supply_v=supply_v, ambient_c=ambient_c), spec)
    assert 1.0 < row["spring_loading_margin"] < 1.2
    assert row["failures"] == "", row["failures"]
    assert row["spring_loading_s"] < spec.spring_loading_horizon_s


def test_a_motor_that_cannot_hold_the_latch_is_reported_beyond_the_motor():
    spec = sweep.load_spec()
    base = next(s for s in sweep.corners(spec) if s["motor_set"] == "filtered_test")
    row = sweep.evaluate(dict(base, supply_v=9.6, ambient_c=39.0), spec)
    assert row["spring_loading_margin"] < 1.0
    assert row["failures"].startswith("spring loading") and "beyond the motor" in row["failures"]
    assert "POSITION_SENSOR" not in row["failures"]
    s = sweep.summarize([row], spec)
    assert s["failed"] == 1 and s["failed_beyond_motor"] == 1


#: sweep samples (seed 1) that failed before this wave's end-game and I2t changes, their parts rounded
PARTS = ("current_sensor.gain_error", "current_sensor.offset_a", "load.gearbox_scale", "motor.inductance_h",
         "motor.inertia_kg_m2", "motor.resistance_ohm", "motor.torque_constant_nm_per_a", "position_sensor.zero_offset_m",
         "runners.cable_friction_dynamic_n", "runners.cable_friction_static_n", "runners.friction_dynamic_nm",
         "runners.friction_static_nm", "spring.preload_m", "spring.stiffness_n_per_m", "supply_sensor.divider_ratio")
FILTERED_SHORT = dict(zip(PARTS, (0.0176, 0.03623, 1.112, 0.004696, 7.167e-06, 1.093, 0.01224, -0.0009496, 4.624, 14.97,
                                  0.002414, 0.006083, 0.05055, 3945.0, 0.2486)))
CHOSEN_16V = dict(zip(PARTS, (0.01885, 0.0587, 0.8452, 0.0001859, 7.462e-06, 0.6829, 0.01179, -0.001012, 3.736, 11.43,
                              0.001545, 0.007193, 0.05074, 4016.0, 0.2486)))


@pytest.mark.parametrize("motor_set, supply_v, ambient_c, parts", [
    # the 5 mH winding's current, lagging the end game, carried the runner back through the
    # band at 4-6 mm/s; cut there, it coasted on: 63 um short out of P
    ("filtered_test", 13.27, -15.8, FILTERED_SHORT),
    # a spring loading and three moves at 15.4 V reached 40.1 A2s of the I2t's 40
    ("chosen", 15.4, 52.6, CHOSEN_16V)])
def test_sweep_samples_that_failed_inside_the_range_now_pass(motor_set, supply_v, ambient_c, parts):
    spec = sweep.load_spec()
    sample = {"sample": 0, "kind": "monte_carlo", "motor_set": motor_set, "supply_v": supply_v,
              "ambient_c": ambient_c, "parts": parts}
    row = sweep.evaluate(sample, spec)
    assert row["failures"] == "", row["failures"]
    assert abs(row["p_to_not_p_error_m"]) <= spec.final_error_m and abs(row["not_p_to_p_error_m"]) <= spec.final_error_m


def test_a_bad_tolerances_file_is_refused_by_name(tmp_path):
    f = tmp_path / "tol.yaml"
    f.write_text("operating_range: {supply_v: [9, 16], ambient_c: [-40, 85], nominal_supply_v: 12, "
                 "nominal_ambient_c: 20, motor_sets: {chosen: ''}}\ntolerances: {motor.resistance_ohm: {dist: cauchy}}\n"
                 "limits: {}\n")
    out = _cli("sweep", "--spec", str(f), "--samples", "2", timeout=60)
    assert out.returncode == 2 and "tolerances.motor.resistance_ohm" in out.stderr and "Traceback" not in out.stderr
    out = _cli("sweep", "--samples", "2", "--out", str(tmp_path / "t.xlsx"), timeout=60)
    assert out.returncode == 2 and ".parquet or .csv" in out.stderr


# ---------------------------------------------------------------------------- on Dask
def test_parkact_sweep_runs_on_a_local_dask_cluster_and_writes_table_and_plot(tmp_path):
    table, png = tmp_path / "sweep.csv", tmp_path / "sweep.png"
    out = _cli("sweep", "--samples", "6", "--corners", "--workers", "2", "--json", "--out", str(table),
               "--plot", str(png))
    assert out.returncode in (0, 1), out.stdout + out.stderr
    s = json.loads(out.stdout.strip().splitlines()[-1])
    assert s["samples"] == 6 + 10 and s["workers"] == 2
    assert out.returncode == (1 if s["failed"] else 0)
    rows = list(csv.DictReader(table.open()))
    assert len(rows) == 16 and [int(r["sample"]) for r in rows] == list(range(16))
    assert sum(1 for r in rows if r["failures"]) == s["failed"] == len(s["failures"])
    assert png.stat().st_size > 10_000
    # the nominal corners pass: the failures the sweep reports are the range's, not the tool's
    nominal = [r for r in rows if r["kind"] == "corner" and float(r["supply_v"]) == 12.0 and float(r["ambient_c"]) == 20.0]
    assert len(nominal) == 2 and all(not r["failures"] for r in nominal), nominal


def test_a_scheduler_that_is_not_there_is_a_one_line_refusal():
    out = _cli("sweep", "--samples", "2", "--scheduler", "tcp://127.0.0.1:9", timeout=120)
    assert out.returncode == 2 and "scheduler" in out.stderr and "Traceback" not in out.stderr, out.stderr[-2000:]


def test_bench_sweep_prints_its_figures_beside_their_yardsticks():
    out = _cli("bench", "sweep", "--json", "--samples", "8")
    assert out.returncode == 0, out.stdout + out.stderr
    f = json.loads(out.stdout.strip().splitlines()[-1])
    assert f["shifts_per_s_per_core"] > 0 and f["worker_scaling"] == f["one_worker_s"] / f["two_workers_s"]
    assert f["worker_scaling_yardstick"] == min(2, f["cores"]) and f["sweep_10k_s_estimate"] > 0
    assert f["two_workers_vs_in_process"] > 0


def test_the_supervisor_estimates_the_winding_and_stops_it_before_its_limit():
    """Back-to-back shifts at 85 degC heat the winding (here a 20 s motor, both in the plant and
    in the controller's copy of its model, to keep the test short): the supervisor's estimate
    follows the plant's winding and trips OVERTEMPERATURE before the insulation's limit."""
    thermal = {"winding_time_constant_s": 20.0}
    plant = Plant(load_plant_params(overrides={"thermal": thermal | {"ambient_c": 85.0}}))
    # (the I2t guard, which trips such back-to-back shifts first at full current, out of the way)
    ctl = ActuatorController(load_controller_params(overrides={"supervisor": {"thermal_time_constant_s": 20.0,
                                                                              "i2t_limit_a2s": 1e6}}))
    loop = ClosedLoop(plant, ctl)
    loop.run(1.0, until=ready_in(Gear.P))
    limit_c = plant.params.thermal.winding_limit_c
    hottest = 0.0
    while loop.t_s < 120.0 and ctl.status.state == State.READY:
        gear = Gear.NOT_P if ctl.status.gear == Gear.P else Gear.P
        ctl.request(gear, loop.t_s)
        loop.run(0.6, until=ready_in(gear))
        hottest = max(hottest, plant.winding.temperature_c)
        assert abs(ctl.supervisor.winding_c - plant.winding.temperature_c) < 5.0
    assert ctl.status.state == State.FAULT and "winding estimated" in ctl.status.message, ctl.status.message
    assert plant.winding.temperature_c > 130.0 and hottest < limit_c
    # a fault reset does not forget the heat (the estimate cools only as the winding does)
    before_c = ctl.supervisor.winding_c
    assert before_c > ctl.p.supervisor.winding_trip_c - 5.0
    ctl.reset(loop.t_s)
    assert ctl.supervisor.winding_c == before_c


# ---------------------------------------------------------------------------- supply profiles
def test_a_supply_ramp_is_linear_in_plant_time_and_bad_ones_are_refused():
    from parkact_plant.driver import PlantDriver
    from parkact_plant.params import load_plant_node_params
    plant = Plant(load_plant_params(overrides={"initial": {"supply_v": 12.0}}))
    d = PlantDriver(plant, load_plant_node_params().watchdog)
    assert "scheduled" in d.schedule_supply(0.1, 9.0, 0.5)
    seen = {}
    for _ in range(700):
        d.advance(1e-3)
        seen[round(d.t_s, 3)] = plant.supply_voltage_v
    assert seen[0.05] == 12.0 and seen[0.35] == pytest.approx(10.5, abs=0.02) and seen[0.7] == 9.0
    for bad in ((float("nan"), 0.0), (9.0, -1.0), (-1.0, 0.0), (9.0, float("inf"))):
        with pytest.raises(ValueError):
            d.schedule_supply(1.0, *bad)


def test_scenario_supply_events_are_parsed_and_refused_with_the_reason():
    from parkact_sim.scenario import ScenarioError, load_scenario, parse_scenario
    sc = load_scenario("supply_range")
    supply = [e for e in sc.events if e.kind == "supply"]
    assert supply and supply[0].value == 16.0 and supply[0].ramp_s == 0.4
    with pytest.raises(ScenarioError, match="supply_v must be a number"):
        parse_scenario({"duration_s": 1.0, "events": [{"t": 0.1, "supply_v": float("nan")}]})
    with pytest.raises(ScenarioError, match="ramp_s only with supply_v"):
        parse_scenario({"duration_s": 1.0, "events": [{"t": 0.1, "gear": "P", "ramp_s": 1.0}]})


def test_the_supply_range_scenario_over_dds_shifts_at_9_v_and_at_16_v():
    """``parkact sim --scenario supply_range``: the three nodes in lockstep, the supply set over
    /parkact/plant/set_supply (a 9 V start, a ramp to 16 V) and the faults 9 and 10: every
    shift arrives, nothing latches, and the current limiter holds the 16 V shift (whose full
    voltage would drive 30 A into the stalled motor) as it holds the 9 V one."""
    out = _cli("sim", "--scenario", "supply_range", "--rtf", "0", "--json", "--quiet", timeout=180)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    s = json.loads(out.stdout.strip().splitlines()[-1])
    phases = s["phases"]
    assert all(p["faults"] == "none" for p in phases), phases
    shifts = [p for p in phases if p["phase"] == "request NOT_P"]
    assert len(shifts) == 2 and all(abs(p["final_cable_m"] - 12e-3) < 0.1e-3 for p in shifts)
    limit_a = load_controller_params().current_limit_a
    assert all(p["peak_current_a"] <= 1.1 * limit_a for p in shifts), shifts
    assert shifts[1]["peak_current_a"] >= shifts[0]["peak_current_a"], shifts
    assert phases[-1]["state"] == "READY" and phases[-1]["final_cable_m"] < 0.1e-3


def test_a_cranking_dip_returns_the_supply_it_found():
    plant = Plant(load_plant_params(overrides={"initial": {"supply_v": 9.0}}))
    from parkact_plant.plant import Fault
    plant.inject(Fault.CRANKING_DIP)
    assert plant.supply_voltage_v == plant.params.fault_levels.crank_dip_v
    for _ in range(int(plant.params.fault_levels.crank_dip_s / 1e-3) + 2):
        plant.step(1e-3, 0.0, False)
    assert plant.supply_voltage_v == 9.0


def test_a_runner_rebounding_off_p_is_not_cut_until_it_stops_moving_back(monkeypatch):
    """Sample 249 of ``parkact sweep --samples 400 --seed 1``: the 5.2 mH set at 13.7 V and
    -24 degC meets P's block at full speed and rebounds slower than the speed estimate's ADC
    noise. Cut at the stop's hold it coasted on to 60 um out of P (the spec: 50 um); the hold
    now ends only once the reading stops moving back (``stop.creep_m``), and it rests in P."""
    import dataclasses
    spec = sweep.load_spec()
    sample = sweep.monte_carlo(spec, 400, seed=1)[249]
    assert sample["motor_set"] == "filtered_test"
    row = sweep.evaluate(sample, spec)
    assert row["failures"] == "", row
    assert abs(row["not_p_to_p_error_m"]) <= spec.final_error_m, row
    shipped = sweep._controller_params()
    monkeypatch.setattr(sweep, "_controller_params", lambda: dataclasses.replace(shipped, stop_creep_m=1.0))
    without = sweep.evaluate(sample, spec)
    assert without["not_p_to_p_error_m"] > spec.final_error_m, without
