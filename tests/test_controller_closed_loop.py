"""The controller core closed-loop against the plant core (no ROS): issue 4's behaviour."""
import re

import numpy as np
import pytest

from parkact_common.codes import FaultBit, Gear, State
from parkact_controller.actuator import ActuatorController
from parkact_controller.params import load_controller_params
from parkact_controller.pid import Pid, PidGains
from parkact_plant.params import load_plant_params
from parkact_plant.plant import Fault, Plant
from parkact_sim.closed_loop import ClosedLoop, Event, driven, ready_in

MOTOR_SETS = [
    pytest.param([], id="chosen_R0.7"),
    pytest.param(["presets/motor_filtered_test.yaml"], id="filtered_R1.1"),
]


def make_loop(plant_files=(), plant_over=None, ctl_over=None, command_delay_periods=0):
    from parkact_common.config import config_path
    pp = load_plant_params(files=[config_path(f) for f in plant_files], overrides=plant_over)
    return ClosedLoop(Plant(pp), ActuatorController(load_controller_params(overrides=ctl_over)),
                      command_delay_periods=command_delay_periods)


def loaded(loop):
    loop.run(1.0, until=ready_in(Gear.P))
    assert loop.controller.status.spring_loaded, loop.controller.status.message
    return loop


def test_spring_loading_completes_and_latches():
    loop = make_loop()
    tr = loop.run(1.0, until=ready_in(Gear.P))
    assert loop.plant.truth.latched
    assert loop.controller.status.state == State.READY
    assert loop.t_s < 0.4                       # quick: the driver must not wait
    assert np.abs(tr["cable"]).max() < 1e-6     # the block holds the cable at P meanwhile


@pytest.mark.parametrize("delay", [0, 1], ids=["lockstep", "free_running"])
@pytest.mark.parametrize("files", MOTOR_SETS)
def test_shifts_reach_targets_within_spec_on_both_motor_sets(files, delay):
    """In lockstep, and as a free-running plant (real time, the rig's MCU) applies a command:
    at its next tick, a period after the sample it answers."""
    loop = loaded(make_loop(files, command_delay_periods=delay))
    cp = loop.controller.p
    stroke = cp.not_p_m - cp.p_m
    for gear, target in ((Gear.NOT_P, cp.not_p_m), (Gear.P, cp.p_m)):
        t0 = loop.t_s
        assert loop.controller.request(gear, t0)[0]
        tr = loop.run(0.6, until=ready_in(gear))
        assert loop.controller.status.state == State.READY, loop.controller.status.message
        m = tr["t"] > t0
        cable = tr["cable"][m]
        over = (cable.max() - target) if gear == Gear.NOT_P else (target - cable.min())
        assert over <= 0.02 * stroke
        assert loop.t_s - t0 < 0.35
        assert abs(loop.plant.truth.cable_position_m - target) <= 0.1e-3


def test_the_current_limiter_adapts_to_the_datasheet_motor_without_a_sensor_fault():
    """R = 0.32 ohm lets twice the chosen set's current through the model-based clamp: the
    measured current scales it down, the shifts still arrive, nothing trips."""
    loop = loaded(make_loop(("presets/motor_datasheet.yaml",)))
    cp = loop.controller.p
    for gear in (Gear.NOT_P, Gear.P):
        loop.controller.request(gear, loop.t_s)
        tr = loop.run(0.6, until=ready_in(gear))
        assert loop.controller.status.state == State.READY and not loop.controller.status.faults, \
            loop.controller.status.message
        # the first period's surge (before any measurement) is shorter than the range check's time
        above = np.abs(tr["current_meas"]) > cp.supervisor.current_range_a
        longest = max((len(run) for run in "".join("x" if a else " " for a in above).split()), default=0)
        assert longest * loop.period_s < cp.supervisor.current_range_time_s
    # without the adaptation the spring loading already trips the current sensor's range check
    loop = make_loop(("presets/motor_datasheet.yaml",), ctl_over={"current_limit": {"min_resistance_ohm": 0.7}})
    loop.run(1.0, until=ready_in(Gear.P))
    assert loop.controller.status.faults & FaultBit.CURRENT_SENSOR


def test_test_gearbox_r_to_n_and_back():
    x = 10.45e-3
    loop = loaded(make_loop(plant_over={"load": {"gearbox": "test_rn"}, "cable": {"not_p_position_m": x}},
                            ctl_over={"load_profile": "test_gearbox", "positions": {"not_p_m": x},
                                      "gear_hysteresis": {"not_p_enter_m": 9.5e-3, "not_p_leave_m": 8.5e-3}}))
    for gear, target in ((Gear.NOT_P, x), (Gear.P, 0.0)):
        loop.controller.request(gear, loop.t_s)
        loop.run(0.6, until=ready_in(gear))
        assert loop.controller.status.state == State.READY
        assert loop.plant.truth.cable_position_m == pytest.approx(target, abs=0.1e-3)


def test_blocked_cable_trips_overcurrent_or_stall_and_motor_stays_off():
    loop = loaded(make_loop())
    loop.plant.inject(Fault.CABLE_BLOCKED)
    t0 = loop.t_s
    loop.controller.request(Gear.NOT_P, t0)
    tr = loop.run(1.0, until=lambda lp: lp.controller.status.state == State.FAULT)
    st = loop.controller.status
    assert st.faults & (FaultBit.OVERCURRENT | FaultBit.STALL | FaultBit.OVERTEMPERATURE)
    sp = loop.controller.p.supervisor
    period = loop.period_s
    if st.faults & FaultBit.OVERCURRENT:
        above = np.where((np.abs(tr["current_meas"]) > sp.rated_current_a) & (tr["t"] > t0))[0]
        first = tr["t"][above[0]]
        assert loop.t_s - first <= sp.overcurrent_time_s + 2 * period
    after = loop.run(0.3)
    tail = after["t"] > loop.t_s - 0.3
    assert not driven(after)[tail].any()


def test_position_sensor_open_stops_the_motor_within_5_periods():
    loop = loaded(make_loop())
    loop.controller.request(Gear.NOT_P, loop.t_s)
    loop.run(0.03)
    assert loop.controller.status.state == State.SHIFTING
    loop.plant.inject(Fault.POSITION_SENSOR_OPEN)
    t_f = loop.t_s
    tr = loop.run(0.05)
    m = tr["t"] > t_f + 5 * loop.period_s
    assert not driven(tr)[m].any()
    assert loop.controller.status.faults & FaultBit.POSITION_SENSOR


def test_power_loss_mid_shift_emergency_motor_off_cable_at_p():
    loop = loaded(make_loop())
    loop.controller.request(Gear.NOT_P, loop.t_s)
    loop.run(0.05)
    loop.plant.inject(Fault.POWER_LOSS)
    tr = loop.run(0.5)
    assert loop.controller.status.state == State.EMERGENCY
    assert loop.controller.status.faults & FaultBit.POWER_LOSS
    assert loop.plant.truth.cable_position_m == 0.0
    assert not tr["enable"][-100:].any()            # open, not braking: the spring turns the motor


def test_refused_request_causes_no_motion():
    loop = make_loop()
    loop.run(0.02)
    assert loop.controller.status.state == State.SPRING_LOADING
    ok, why = loop.controller.request(Gear.NOT_P, loop.t_s)
    assert not ok and "spring loading" in why
    loaded(loop)
    before = loop.plant.truth.cable_position_m
    for bad in (Gear.R, 7, 255, "x"):
        ok, why = loop.controller.request(bad, loop.t_s)
        assert not ok and "refused" in why
    loop.run(0.2)
    assert loop.plant.truth.cable_position_m == before
    assert loop.controller.status.state == State.READY


@pytest.mark.parametrize("law", ["pid", "braking_curve"])
def test_anti_windup_after_long_saturation_overshoot_within_spec(law):
    loop = loaded(make_loop(ctl_over={"laws": {"p_to_not_p": law}}))
    loop.plant.inject(Fault.CABLE_BLOCKED)       # held: the PI saturates ...
    loop.controller.request(Gear.NOT_P, loop.t_s)
    loop.run(0.1)
    assert loop.controller.status.state == State.SHIFTING
    if law == "pid":
        assert loop.controller.pid.saturated
    else:                                         # (the curve has no integral: it drives flat out, the limiter caps the current)
        assert abs(loop.controller.command.voltage_v) > 0.5 * loop.controller.p.supply_voltage_v or \
            abs(loop.plant.truth.motor_current_a) > 0.8 * loop.controller.p.current_limit_a
    loop.plant.inject(Fault.CLEAR)                # ... then let go
    t0 = loop.t_s
    tr = loop.run(0.6, until=ready_in(Gear.NOT_P))
    cp = loop.controller.p
    assert loop.controller.status.state == State.READY, loop.controller.status
    assert tr["cable"][tr["t"] > t0].max() - cp.not_p_m <= 0.02 * (cp.not_p_m - cp.p_m)


# ---------------------------------------------------------------------------- PID
def test_pid_rejects_invalid_gains_and_limits():
    for bad in (dict(kp=-1.0, ki=1.0), dict(kp=float("nan"), ki=1.0), dict(kp=0.0, ki=0.0)):
        with pytest.raises(ValueError):
            PidGains(**bad)
    with pytest.raises(ValueError, match="integral_limit"):
        Pid(PidGains(1.0, 1.0), 12.0, integral_limit=0.0)


def test_pid_dt_zero_is_safe_and_gain_change_is_bumpless():
    pid = Pid(PidGains(100.0, 1000.0), 12.0)
    for _ in range(50):
        u = pid.update(0.01, 0.0, 1e-3)
    assert pid.update(0.01, 0.0, 0.0) == u            # dt = 0: last output, no integration
    ui = pid.u_i
    pid.set_gains(PidGains(100.0, 5000.0))            # a new ki changes no output by itself
    assert pid.u_i == ui
    assert pid.update(0.01, 0.0, 1e-9) == pytest.approx(100.0 * 0.01 + ui, abs=1e-6)


@pytest.mark.parametrize("mode", ["back_calculation", "conditional"])
def test_pid_anti_windup_bounds_integral_under_saturation(mode):
    pid = Pid(PidGains(10.0, 1000.0), 12.0, anti_windup=mode, integral_limit=12.0)
    for _ in range(5000):
        pid.update(10.0, 0.0, 1e-3)                  # huge error: saturated for 5 s
    assert pid.output == 12.0
    assert pid.u_i <= 12.0
    # the error reverses: the output leaves saturation at once, not after unwinding
    assert pid.update(-0.5, 0.0, 1e-3) < 12.0


def test_position_sensor_stuck_mid_shift_stops_before_the_mechanism_end():
    # a frozen reading while the motor turns used to go unnoticed for 50 ms: the loop, seeing
    # no progress, drove the runner into the 28 mm screw stop, far past not-P
    loop = loaded(make_loop())
    loop.controller.request(Gear.NOT_P, loop.t_s)
    loop.run(0.05)
    loop.plant.inject(Fault.POSITION_SENSOR_STUCK)
    t_f = loop.t_s
    tr = loop.run(0.3)
    assert loop.controller.status.faults & FaultBit.POSITION_SENSOR
    off = tr["t"][(tr["t"] > t_f) & ~driven(tr)]
    assert off[0] - t_f <= 0.010                                    # 10 periods
    assert loop.plant.truth.cable_position_m < loop.controller.p.not_p_m


def test_open_position_sensor_while_holding_is_a_sensor_fault_not_a_power_loss():
    loop = loaded(make_loop())
    loop.plant.inject(Fault.POSITION_SENSOR_OPEN)
    loop.run(0.05)
    st = loop.controller.status
    assert st.state == State.FAULT and st.faults == FaultBit.POSITION_SENSOR


def test_fault_matrix_on_the_core_every_plant_fault_in_every_phase_as_required():
    """Power loss ends at P; sensor faults cut the motor in 5 periods and the braking bridge
    stops a runner cut mid-shift within the stopping distance; blocked cables trip; a killed
    controller meets the plant's command watchdog, in the core as over DDS."""
    from parkact_sim.fault_judge import CORE_FAULTS, KNOWN_UNMET, RANGE_FAULTS, load_spec, run_core_case
    spec = load_spec()
    rows = {(f, ph): run_core_case(f, ph, spec) for f in CORE_FAULTS for ph in spec.phases}
    assert {f for f, _ in rows} >= {"controller_killed", "power_loss", *RANGE_FAULTS}
    failed = [row for key, row in rows.items() if not row.passed and key not in KNOWN_UNMET]
    assert not failed, failed
    # the rows the physics does not let pass still fail, and only by the coast they are listed for
    for key in KNOWN_UNMET:
        row = rows[key]
        assert not row.passed and "motor off" in row.observed and "further from P after the cut" in row.observed, row


@pytest.mark.parametrize("fault", ["motor_open", "undervoltage"])
def test_a_move_out_of_p_that_loses_its_drive_is_undone_by_the_spring(fault):
    """Mid-way out of P at full speed, the drive lost (the armature open: nothing brakes; the
    supply below the bridge's undervoltage: the bridge is off): the controller releases the latch
    and the spring takes the cable back to P, instead of the runner coasting on ~18 mm toward the
    screw's stop. Moving toward P, the same fault releases nothing (the block at P stops it)."""
    from parkact_sim.closed_loop import Event
    from parkact_sim.fault_judge import load_spec

    def run(requests, t_f):
        loop = ClosedLoop(Plant(load_plant_params()), ActuatorController(load_controller_params()))
        tr = loop.run(t_f + 0.4, events=[*requests, Event(t_f, "fault", int(Fault[fault.upper()]))])
        return loop, tr

    spec = load_spec()
    loop, tr = run([Event(0.40, "gear", int(Gear.NOT_P))], 0.45)
    st = loop.controller.status
    bit = FaultBit.DRIVE_CIRCUIT if fault == "motor_open" else FaultBit.UNDERVOLTAGE
    assert st.state == State.EMERGENCY and st.faults & bit and not st.spring_loaded, st
    truth = loop.plant.truth
    assert not truth.latched and not truth.magnet_powered and truth.cable_position_m <= spec.at_p_m
    k = np.searchsorted(tr["t"], 0.45)
    # it was on its way out; from the fault on it went no further than a braked runner may
    assert 2e-3 < tr["cable"][k] and tr["cable"][k:].max() - tr["cable"][k] < spec.stopping_distance_m
    assert loop.controller.command.release_latch and not loop.controller.command.enable
    # the other way: toward P the block ends the coast; the magnet holds
    loop, tr = run([Event(0.40, "gear", int(Gear.NOT_P)), Event(0.80, "gear", int(Gear.P))], 0.83)
    assert loop.plant.truth.latched and loop.plant.truth.magnet_powered
    assert not loop.controller.command.release_latch and loop.controller.status.state != State.EMERGENCY


@pytest.mark.parametrize("stall_s", [0.03, 0.11])
@pytest.mark.parametrize("gear", [Gear.NOT_P, Gear.P])
def test_a_shift_whose_commands_stall_mid_way_goes_on_when_they_come_back(gear, stall_s):
    """The commands lost for 30 or 110 ms mid-shift (a host descheduled, a link stalled): the
    plant's watchdog brakes, and says so on its current samples; the controller, told the bridge
    was not its to drive, reads no broken drive into the missing current and the lost motion,
    and the shift ends in its gear when the commands reach the plant again. (Before the samples
    said so, the 4 ms no-current rule latched DRIVE_CIRCUIT, out of P an EMERGENCY.)"""
    loop = loaded(make_loop(command_delay_periods=1))
    if gear == Gear.P:
        assert loop.controller.request(Gear.NOT_P, loop.t_s)[0]
        loop.run(0.6, until=ready_in(Gear.NOT_P))
    cp = loop.controller.p
    t0 = loop.t_s
    assert loop.controller.request(gear, t0)[0]
    loop.run(0.05)                                   # under way at speed
    assert loop.controller.status.state == State.SHIFTING
    loop.stall_link(stall_s)
    loop.run(1.0, until=ready_in(gear))
    st = loop.controller.status
    assert loop.driver.watchdog_trips == 1          # the plant's watchdog did take the bridge
    assert st.state == State.READY and st.faults == 0, st.message
    target = cp.not_p_m if gear == Gear.NOT_P else cp.p_m
    assert abs(loop.plant.truth.cable_position_m - target) < 0.5e-3
    assert loop.plant.truth.latched and loop.t_s - t0 < 0.35 + stall_s + loop.driver.watchdog.brake_s


@pytest.mark.parametrize("latency_s", [0.0, 0.02])
def test_no_current_under_a_full_command_waits_for_the_commands_latency(latency_s):
    """A full command and no current: DRIVE_CIRCUIT after power_loss_time_s in lockstep; against
    a wall-clock plant, whose bridge takes a command up to its watchdog time late, only that much
    later. A sample flagged watchdog_tripped is never such evidence."""
    from parkact_controller.supervisor import Supervisor
    p = load_controller_params().supervisor
    sup = Supervisor(p)
    sup.command_latency_s = latency_s
    dt = 1e-3

    def period(k, watchdog_tripped=False):
        t = k * dt
        return sup.check(t, 10e-3 + k * 1e-6, t, 0.0, t, 12.0, True, False, dt, supply_v=12.0,
                         watchdog_tripped=watchdog_tripped)
    for k in range(1, 200):                             # the plant's watchdog held the bridge
        assert period(k, watchdog_tripped=True) == FaultBit.NONE
    limit_s = p.power_loss_time_s + latency_s
    k = 200
    while not period(k):
        k += 1
    assert sup.faults & FaultBit.DRIVE_CIRCUIT, sup.reason
    assert limit_s <= (k - 200) * dt <= limit_s + 2 * dt


@pytest.mark.parametrize("latency_s", [0.0, 0.02])
def test_a_frozen_pot_is_judged_once_the_command_can_have_reached_the_bridge(latency_s):
    """Driven hard, the pot frozen, a turning motor's current: POSITION_SENSOR once the drive has
    settled (stuck_settle_s), and against a wall-clock plant only after its command latency too
    (the bridge may still apply an older, weaker command, the runner at rest on it)."""
    from parkact_controller.supervisor import Supervisor
    p = load_controller_params().supervisor
    sup = Supervisor(p)
    sup.command_latency_s = latency_s
    dt, k = 1e-3, 1
    while not sup.check(k * dt, 5e-3, k * dt, 2.0, k * dt, 12.0, True, False, dt, supply_v=12.0):
        k += 1
    assert sup.faults & FaultBit.POSITION_SENSOR and "frozen" in sup.reason, sup.reason
    assert p.stuck_settle_s + latency_s <= k * dt <= p.stuck_settle_s + latency_s + p.stuck_time_s + 3 * dt


@pytest.mark.parametrize("files", [(), ("presets/motor_datasheet.yaml",), ("presets/motor_filtered_test.yaml",)])
def test_braking_distance_bounds_the_matrix_allowance(files):
    """config/faults.yaml's stopping distance is the physics, not a wish: the runner driven at
    full voltage (beyond any shift profile) and then braked stops within it."""
    from parkact_common.config import config_path
    from parkact_sim.fault_judge import load_spec
    pp = load_plant_params(files=[config_path(f) for f in files], overrides={"initial": {"spring_loaded": True}})
    plant = Plant(pp)
    for _ in range(60):
        plant.step(1e-3, pp.bridge.supply_voltage_v, True)
    x0, v0 = plant.truth.cable_position_m, plant.truth.cable_speed_m_s
    for _ in range(200):
        plant.step(1e-3, 0.0, True)
    assert v0 > 0.1 and abs(plant.truth.cable_speed_m_s) < 1e-3
    assert plant.truth.cable_position_m - x0 <= load_spec().stopping_distance_m


def test_braking_bridge_stops_a_runner_cut_mid_shift_sooner_than_coasting():
    """The reaction to a fault shorts the armature (fault_brake_s) instead of opening the bridge."""
    from parkact_sim.fault_judge import load_spec, run_core_case
    spec = load_spec()
    coast = run_core_case("position_sensor_open", "shift_p_to_not_p", spec)
    assert coast.passed, coast
    moved = {}
    for brake_s in (0.0, 0.05):
        loop = loaded(make_loop(ctl_over={"supervisor": {"fault_brake_s": brake_s}}))
        loop.controller.request(Gear.NOT_P, loop.t_s)
        loop.run(0.05)
        loop.plant.inject(Fault.POSITION_SENSOR_OPEN)
        x0 = loop.plant.truth.cable_position_m
        loop.run(0.2)
        moved[brake_s] = loop.plant.truth.cable_position_m - x0
    assert moved[0.05] < 0.5 * moved[0.0], moved


def test_every_shipped_scenario_is_valid_and_runs_on_the_core():
    from parkact_common.config import config_dir
    from parkact_sim.scenario import load_scenario
    files = sorted((config_dir() / "scenarios").glob("*.yaml"))
    assert {f.stem for f in files} >= {"demo", "spring_loading", "shift_cycle", "emergency", "no_load",
                                       "blocked_cable", "test_gearbox_rn"}
    for f in files:
        sc = load_scenario(str(f))
        pp = load_plant_params(files=sc.params, overrides=sc.plant)
        loop = ClosedLoop(Plant(pp), ActuatorController(load_controller_params(files=sc.params,
                                                                               overrides=sc.controller)))
        # (vehicle events need the selector: tests/test_interlocks_scenario.py runs them over DDS)
        loop.run(sc.duration_s, events=[e for e in sc.events if e.kind != "vehicle"])
        assert loop.controller.status.spring_loaded or loop.controller.status.state in (State.FAULT, State.EMERGENCY)


@pytest.mark.parametrize("doc, fragment", [
    ({"duration_s": 1.0, "events": [{"t": 0.1, "gear": "X"}]}, "unknown gear"),
    ({"duration_s": 1.0, "events": [{"t": 2.0, "gear": "P"}]}, "within [0, duration_s]"),
    ({"duration_s": float("nan")}, "duration_s"),
    ({"duration_s": 1.0, "events": [{"t": 0.1, "fault": "meteor"}]}, "unknown fault"),
    ({"duration_s": 1.0, "colour": "red"}, "unknown key"),
])
def test_bad_scenarios_are_refused_with_the_reason(doc, fragment):
    from parkact_sim.scenario import ScenarioError, parse_scenario
    with pytest.raises(ScenarioError, match=re.escape(fragment)):
        parse_scenario(doc)


def shift_times(loop, n):
    """request -> READY, s, for n alternating shifts (not-P first)."""
    times = {Gear.NOT_P: [], Gear.P: []}
    for k in range(n):
        gear = Gear.NOT_P if k % 2 == 0 else Gear.P
        t0 = loop.t_s
        assert loop.controller.request(int(gear), t0)[0]
        loop.run(1.0, until=lambda lp: lp.t_s > t0 + 0.002 and lp.controller.status.state == State.READY
                 and lp.controller.status.gear == gear)
        times[gear].append(loop.t_s - t0)
        loop.run(0.15)
    return {g: np.array(v) for g, v in times.items()}


PID_OUT_OF_P = {"laws": {"p_to_not_p": "pid"}}


def test_stop_band_exit_margin_keeps_shift_times_repeatable():
    # the PID's overshoot rests at the band's edge; with the exit margin the hold is not
    # restarted by each ADC count of noise: shift times within a few periods
    times = shift_times(loaded(make_loop(ctl_over=PID_OUT_OF_P)), 40)
    assert max(float(v.max() - v.min()) for v in times.values()) <= 3.5e-3, times


def test_without_the_exit_margin_the_shift_times_spread():
    # the edge effect the margin is there for (shift times over ~11 ms)
    times = shift_times(loaded(make_loop(ctl_over={**PID_OUT_OF_P, "stop": {"exit_margin_m": 0.0}})), 40)
    assert max(float(v.max() - v.min()) for v in times.values()) > 3.5e-3, times


def test_shift_times_on_the_braking_curve_are_repeatable():
    # out of P the curve approaches from below and stops still; the first shift runs on the
    # prior's armature, the rest on the estimate (and a winding warming by a few kelvin). (It
    # brakes at the current limit: at 12 V the I2t estimate of such back-to-back shifts settles
    # at 30 of its 50 A2s; at 16 V five a quarter second apart trip it).
    # Its hold starts only once the runner is still, which the speed estimate's ADC-count noise
    # delays by a period or two now and then: within 7 periods of 140 ms
    times = shift_times(loaded(make_loop()), 20)
    assert max(float(v.max() - v.min()) for v in times.values()) <= 7e-3, times

def test_a_gap_in_the_measurements_is_a_measurement_timeout_not_current_across_it():
    """A real-time controller descheduled for 335 ms once counted the current over the whole gap
    into its I2t estimate and latched OVERTEMPERATURE mid-shift: the gap itself is the fault."""
    loop = loaded(make_loop())
    ctl = loop.controller
    t = loop.t_s + 0.335
    ctl.update(t, ctl.position_m, t, 13.7, t)
    st = ctl.status
    assert st.faults & FaultBit.MEASUREMENT_TIMEOUT and not st.faults & FaultBit.OVERTEMPERATURE
    assert "ms apart, more than the" in st.message
    # a gap within max_sample_gap_s (a descheduled real-time controller) is blind time: no fault,
    # and no more than the measurement timeout of it heats the I2t estimate
    loop = loaded(make_loop())
    ctl = loop.controller
    sp = ctl.p.supervisor
    before = ctl.supervisor.i2t_a2s
    t = loop.t_s + 0.5 * sp.max_sample_gap_s
    ctl.update(t, ctl.position_m, t, 13.7, t)
    assert not ctl.status.faults
    assert ctl.supervisor.i2t_a2s - before <= (13.7 ** 2 - sp.continuous_current_a ** 2) * sp.measurement_timeout_s + 1e-9



def test_after_the_supply_is_lost_the_motor_is_never_driven_again():
    """The demo's power loss in not-P at rest: the measured supply shows it at once, EMERGENCY
    within a period, and from then on motor off while the spring returns the cable to P (before,
    the loss showed only once the spring had moved the runner, and the position control pushed
    back at -10 V in between)."""
    from parkact_sim.scenario import load_scenario
    sc = load_scenario("demo")
    loop = make_loop()
    tr = loop.run(sc.duration_s, events=sc.events)
    t_loss = next(e.t_s for e in sc.events if e.kind == "fault")
    period = loop.period_s
    after = tr["t"] > t_loss + 1e-9
    em = np.flatnonzero(after & (tr["state"] == State.EMERGENCY))
    assert len(em) and tr["t"][em[0]] - t_loss <= 2 * period + 1e-9
    assert not driven(tr)[after].any()
    assert abs(tr["cable"][-1]) <= 0.1e-3


def test_a_free_running_plant_applies_each_command_a_period_late():
    runs = {}
    for delay in (0, 1):
        loop = loaded(make_loop(command_delay_periods=delay))
        loop.controller.request(Gear.NOT_P, loop.t_s)
        tr = loop.run(0.02)
        runs[delay] = tr
    first = {d: int(np.argmax(driven(tr))) for d, tr in runs.items()}
    assert driven(runs[0]).any() and first[1] == first[0] + 1, first
    # the same first command, one period later
    assert runs[1]["voltage_cmd"][first[1]] == runs[0]["voltage_cmd"][first[0]]
    with pytest.raises(ValueError, match="command_delay_periods"):
        make_loop(command_delay_periods=2)


def test_the_status_dates_each_state_from_the_period_it_was_entered():
    """``Status.state_since_s`` (published as ``ActuatorStatus.state_since``): SHIFTING from the
    request, READY from the period the move ended, whenever the status is read."""
    loop = loaded(make_loop())
    period_s = loop.period_s
    t_request = loop.t_s
    loop.apply(Event(t_request, "gear", int(Gear.NOT_P)))
    assert loop.controller.status.state == State.SHIFTING
    assert loop.controller.status.state_since_s == t_request
    tr = loop.run(1.0, until=ready_in(Gear.NOT_P))
    loop.run(0.2)                                     # read later: the same date
    st = loop.controller.status
    first_ready = np.flatnonzero((tr["state"] == State.READY) & (tr["t"] > t_request))[0]
    # (a row is stamped at its period's end; the update that changed the state ran at its start)
    assert st.state == State.READY and abs(st.state_since_s - (tr["t"][first_ready] - period_s)) < 1e-9
    assert st.state_since_s - t_request > 0.05
