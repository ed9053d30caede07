"""Typed, validated controller parameters from ``config/controller.yaml``."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping

from parkact_common.codes import Gear
from parkact_common.config import config_path
from parkact_common.params_io import ParameterError, Reader, load_params

from .armature_estimate import EstimatorParams
from .braking_curve import BrakingCurveParams
from .pid import ANTI_WINDUP_MODES, PidGains

NODE_NAME = "controller"
#: the gain sets: spring loading, and the shift move classes (out of P, into P, between two
#: gears neither of which is P, the thesis's test gearbox)
CONDITIONS = ("spring_loading", "p_to_not_p", "not_p_to_p", "gear_to_gear", "test_gearbox")
#: how a move class is controlled: its PID on its reference, or the braking curve (braking_curve.py)
LAWS = ("pid", "braking_curve")


@dataclass(frozen=True)
class SupervisorParams:
    rated_current_a: float
    overcurrent_time_s: float
    spring_loading_overcurrent_time_s: float
    continuous_current_a: float
    i2t_limit_a2s: float
    i2t_cooling_per_s: float
    thermal_ambient_c: float
    thermal_copper_alpha_per_k: float
    thermal_resistance_k_per_w: float
    thermal_time_constant_s: float
    winding_trip_c: float
    stall_voltage_v: float
    stall_speed_m_s: float
    stall_time_s: float
    position_rail_margin_m: float
    position_sensor_min_m: float
    position_sensor_max_m: float
    max_speed_m_s: float
    stuck_voltage_v: float
    stuck_time_s: float
    stuck_settle_s: float
    supply_min_drive_v: float
    current_rest_max_a: float
    current_rest_settle_s: float
    current_rest_time_s: float
    stuck_current_fraction: float
    stall_model_resistance_ohm: float
    stuck_current_rise_a: float
    current_range_a: float
    current_range_time_s: float
    measurement_timeout_s: float
    max_sample_gap_s: float
    shift_timeout_s: float
    supply_lost_v: float
    power_loss_voltage_v: float
    power_loss_current_a: float
    power_loss_time_s: float
    release_jump_m: float
    fault_brake_s: float


@dataclass(frozen=True)
class ControllerParams:
    control_period_s: float
    supply_voltage_v: float
    supply_saturation_margin_v: float
    p_m: float
    not_p_m: float
    gears: tuple                 # the gears offered: (P, NOT_P) or (P, R, N, D) (presets/prnd.yaml)
    gear_positions_m: dict       # Gear -> the runner's target there
    gear_enter_m: float          # R, N, D: the gear is reported within this of its position ...
    gear_leave_m: float          # ... and left beyond this
    spring_loaded_m: float
    relaxed_m: float
    p_enter_m: float
    p_leave_m: float
    not_p_enter_m: float
    not_p_leave_m: float
    stop_tolerance_m: float
    stop_hold_s: float
    stop_exit_margin_m: float
    stop_creep_m: float
    stop_creep_window_s: float
    resume_band_m: float
    resume_limit: int
    resume_window_s: float
    correction_max_s: float
    load_profile: str
    gains: Mapping[str, PidGains]
    profiles: Mapping[str, tuple[float, float, float]]  # condition -> (max speed m/s, accel, decel m/s^2)
    laws: Mapping[str, str]      # condition -> "pid" | "braking_curve"
    braking_curve: BrakingCurveParams
    estimator: EstimatorParams
    anti_windup: str
    tracking_gain_per_s: float
    integral_limit_v: float
    derivative_filter_s: float
    spring_timeout_s: float
    latch_tolerance_m: float
    latch_confirm_s: float
    release_rise_m: float
    spring_full_drive_below_m_s: float
    max_attempts: int
    profile_enabled: bool
    profile_max_lag_m: float
    current_limit_a: float
    limiter_min_resistance_ohm: float
    limiter_recovery_per_s: float
    speed_filter_s: float
    supervisor: SupervisorParams
    raw: Mapping = field(repr=False, compare=False, default_factory=dict)


def parse_controller_params(raw: Mapping) -> ControllerParams:
    r = Reader(raw)
    pos = r.sub("positions")
    hyst = r.sub("gear_hysteresis")
    stop = r.sub("stop")
    gains = {}
    profiles = {}
    prof = r.sub("profile")
    g = r.sub("gains")
    for cond in CONDITIONS:
        gc = g.sub(cond)
        # a condition may set its own reference limits; else the profile group's
        accel = gc.positive("max_accel_m_s2") if gc.has("max_accel_m_s2") else prof.positive("max_accel_m_s2")
        profiles[cond] = (gc.positive("max_speed_m_s") if gc.has("max_speed_m_s") else prof.positive("max_speed_m_s"),
                          accel, gc.positive("max_decel_m_s2") if gc.has("max_decel_m_s2") else accel)
        try:
            gains[cond] = PidGains(gc.number("kp", 0.0), gc.number("ki", 0.0),
                                   gc.number("kd", 0.0) if gc.has("kd") else 0.0)
        except ValueError as exc:
            raise ParameterError(f"parameter 'gains.{cond}': {exc}") from None
    laws_raw = r.sub("laws")
    laws = {}
    for cond in CONDITIONS:
        laws[cond] = laws_raw.choice(cond, LAWS) if laws_raw.has(cond) else "pid"
    unknown = set(laws_raw.keys()) - set(CONDITIONS)
    if unknown:
        raise ParameterError(f"parameter 'laws': no move class {', '.join(sorted(unknown))} "
                             f"(there are {', '.join(CONDITIONS)})")
    if laws["spring_loading"] != "pid":
        raise ParameterError("parameter 'laws.spring_loading' must be pid (the latch, not a target, ends it)")
    bc = r.sub("braking_curve")
    braking = BrakingCurveParams(margin=bc.number("margin", 0.1, 1.0),
                                 margin_drop_per_ms_l_over_r=bc.number("margin_drop_per_ms_l_over_r", 0.0, 1.0),
                                 effective_mass_kg=bc.positive("effective_mass_kg"),
                                 speed_gain_v_s_per_m=bc.positive("speed_gain_v_s_per_m"),
                                 end_gain_per_s=bc.positive("end_gain_per_s"), delay_s=bc.number("delay_s", 0.0, 0.05),
                                 # (a proportional current loop faster than two periods rings)
                                 current_loop_time_constant_s=bc.number("current_loop_time_constant_s",
                                                                        2.0 * r.positive("control_period_s"), 1.0),
                                 stop_max_speed_m_s=bc.positive("stop_max_speed_m_s"),
                                 stop_max_speed_away_m_s=bc.positive("stop_max_speed_away_m_s"))
    es = bc.sub("estimator")
    cl = r.sub("current_limit")
    estimator = EstimatorParams(
        resistance_ohm=cl.positive("resistance_ohm"), inductance_h=es.number("inductance_h", 0.0, 1.0),
        back_emf_v_s_per_m=cl.positive("back_emf_v_s_per_m"),
        # (the prior's spreads are squared into its covariance: bounded, a fuzzed 1e154 overflowed)
        resistance_sigma_ohm=es.number("resistance_sigma_ohm", 1e-9, 10.0),
        inductance_sigma_h=es.number("inductance_sigma_h", 1e-12, 1.0),
        back_emf_sigma_v_s_per_m=es.number("back_emf_sigma_v_s_per_m", 1e-9, 1000.0),
        resistance_walk_ohm=es.number("resistance_walk_ohm", 0.0, 1.0), inductance_walk_h=es.number("inductance_walk_h", 0.0, 1.0),
        back_emf_walk_v_s_per_m=es.number("back_emf_walk_v_s_per_m", 0.0, 100.0),
        noise_v=es.positive("noise_v"), gate_sigma=es.positive("gate_sigma"),
        min_current_a=es.number("min_current_a", 0.0, 100.0),
        resistance_range_ohm=(es.positive("resistance_min_ohm"), es.positive("resistance_max_ohm")),
        inductance_range_h=(es.number("inductance_min_h", 0.0, 1.0), es.number("inductance_max_h", 0.0, 1.0)),
        back_emf_range_v_s_per_m=(es.positive("back_emf_min_v_s_per_m"), es.positive("back_emf_max_v_s_per_m")))
    slowest_s = estimator.inductance_range_h[1] / estimator.resistance_range_ohm[0]
    if braking.margin_at(slowest_s) < 0.1:
        raise ParameterError(f"parameters 'braking_curve.margin' and 'margin_drop_per_ms_l_over_r' leave a margin of "
                             f"{braking.margin_at(slowest_s):.2f} for the slowest winding the estimator allows "
                             f"(L/R {slowest_s * 1e3:.1f} ms); it must stay >= 0.1")
    for name, (lo, hi) in (("resistance", estimator.resistance_range_ohm), ("inductance", estimator.inductance_range_h),
                           ("back_emf", estimator.back_emf_range_v_s_per_m)):
        if not lo < hi:
            raise ParameterError(f"parameters 'braking_curve.estimator.{name}_min/max' must satisfy min < max")
    # the prior is what the current limiter runs on before the estimate learnt anything
    for name, prior, (lo, hi) in (("current_limit.resistance_ohm", estimator.resistance_ohm, estimator.resistance_range_ohm),
                                  ("current_limit.back_emf_v_s_per_m", estimator.back_emf_v_s_per_m,
                                   estimator.back_emf_range_v_s_per_m),
                                  ("braking_curve.estimator.inductance_h", estimator.inductance_h,
                                   estimator.inductance_range_h)):
        if not lo <= prior <= hi:
            raise ParameterError(f"parameter '{name}' = {prior:g} must lie within the estimator's range [{lo:g}, {hi:g}]")
    pid = r.sub("pid")
    sl = r.sub("spring_loading")
    sv = r.sub("supervisor")
    # all non-negative but the pot's lower end, which may sit below the runner's zero
    sup = SupervisorParams(**{k: sv.number(k) if k in ("position_sensor_min_m", "thermal_ambient_c") else sv.number(k, 0.0)
                              for k in SupervisorParams.__dataclass_fields__})
    for k in ("overcurrent_time_s", "spring_loading_overcurrent_time_s", "measurement_timeout_s", "shift_timeout_s", "power_loss_time_s",
              "stall_time_s", "stuck_time_s", "rated_current_a", "current_range_a", "i2t_limit_a2s",
              "thermal_resistance_k_per_w", "thermal_time_constant_s", "winding_trip_c"):
        if getattr(sup, k) <= 0.0:
            raise ParameterError(f"parameter 'supervisor.{k}' must be > 0")
    p = ControllerParams(
        control_period_s=r.number("control_period_s", 1e-5, 0.1),
        supply_voltage_v=r.positive("supply_voltage_v"),
        supply_saturation_margin_v=r.number("supply_saturation_margin_v", 0.0, 5.0),
        p_m=pos.number("p_m"), not_p_m=pos.number("not_p_m"),
        gears=r.gears("gears"), gear_positions_m={Gear.P: pos.number("p_m"), Gear.NOT_P: pos.number("not_p_m"),
                                           Gear.R: pos.number("r_m"), Gear.N: pos.number("n_m"),
                                           Gear.D: pos.number("d_m")},
        gear_enter_m=hyst.positive("enter_m"), gear_leave_m=hyst.positive("leave_m"),
        spring_loaded_m=pos.number("spring_loaded_m"), relaxed_m=pos.number("relaxed_m"),
        p_enter_m=hyst.number("p_enter_m"), p_leave_m=hyst.number("p_leave_m"),
        not_p_enter_m=hyst.number("not_p_enter_m"), not_p_leave_m=hyst.number("not_p_leave_m"),
        stop_tolerance_m=stop.positive("tolerance_m"), stop_hold_s=stop.number("hold_s", 0.0),
        stop_exit_margin_m=stop.number("exit_margin_m", 0.0),
        stop_creep_m=stop.positive("creep_m"), stop_creep_window_s=stop.number("creep_window_s", 0.0, 1.0),
        resume_band_m=stop.positive("resume_band_m"),
        resume_limit=stop.integer("resume_limit", 1, 1000),
        resume_window_s=stop.number("resume_window_s", 0.01, 3600.0),
        correction_max_s=stop.number("correction_max_s", 0.01, 60.0),
        load_profile=r.choice("load_profile", ("customer", "test_gearbox")),
        gains=gains,
        profiles=profiles,
        laws=laws, braking_curve=braking, estimator=estimator,
        anti_windup=pid.choice("anti_windup", ANTI_WINDUP_MODES),
        tracking_gain_per_s=pid.positive("tracking_gain_per_s"),
        integral_limit_v=pid.positive("integral_limit_v"),
        derivative_filter_s=pid.positive("derivative_filter_s"),
        spring_timeout_s=sl.positive("timeout_s"), latch_tolerance_m=sl.positive("latch_tolerance_m"),
        latch_confirm_s=sl.positive("latch_confirm_s"), release_rise_m=sl.positive("release_rise_m"),
        spring_full_drive_below_m_s=sl.positive("full_drive_below_m_s"),
        max_attempts=sl.integer("max_attempts", 1, 10),
        profile_enabled=prof.boolean("enabled"),
        profile_max_lag_m=prof.positive("max_lag_m"),
        current_limit_a=r.sub("current_limit").positive("limit_a"),
        limiter_min_resistance_ohm=r.sub("current_limit").positive("min_resistance_ohm"),
        limiter_recovery_per_s=r.sub("current_limit").positive("recovery_per_s"),
        speed_filter_s=r.sub("current_limit").positive("speed_filter_s"),
        supervisor=sup, raw=dict(raw))
    if not p.p_m < p.p_enter_m < p.p_leave_m < p.not_p_leave_m < p.not_p_enter_m < p.not_p_m:
        raise ParameterError("parameters 'gear_hysteresis.*' must satisfy p_m < p_enter < p_leave < "
                             "not_p_leave < not_p_enter < not_p_m")
    order = [p.gear_positions_m[g] for g in p.gears]
    if len(p.gears) > 2 and (order != sorted(order) or min(b - a for a, b in zip(order, order[1:])) <= 2 * p.gear_leave_m
                             or not p.gear_enter_m < p.gear_leave_m):
        raise ParameterError("parameters 'positions.*_m' of the gears offered must ascend P < R < N < D, more than "
                             "2 x gear_hysteresis.leave_m apart, with gear_hysteresis.enter_m < leave_m")
    if p.resume_band_m <= p.stop_tolerance_m:
        raise ParameterError("parameter 'stop.resume_band_m' must exceed 'stop.tolerance_m'")
    return p


def load_controller_params(files: Iterable[str | Path] = (), overrides: Mapping | None = None) -> ControllerParams:
    return parse_controller_params(load_params([config_path("controller.yaml"), *files], NODE_NAME, overrides))


@dataclass(frozen=True)
class ControllerNodeParams:
    """The controller node's own parameters (``node.*``). Which of each pair applies is the
    plant's timing, told by the measurements' stamps (see ``controller_node``): lockstep sim
    time, or the wall clock of a real-time plant or rig."""

    measurement_stale_wall_s: float
    realtime_measurement_stale_wall_s: float
    realtime_boot_settle_s: float
    realtime_boot_max_gap_s: float
    realtime_command_latency_s: float
    fifo_priority: int
    realtime_fifo_priority: int
    housekeeping_s: float
    autostart: bool
    loop_reliability: str
    stop_flush_s: float


def parse_controller_node_params(raw: Mapping) -> ControllerNodeParams:
    n = Reader(raw).sub("node")
    return ControllerNodeParams(
        measurement_stale_wall_s=n.number("measurement_stale_wall_s", 1e-3, 60.0),
        realtime_measurement_stale_wall_s=n.number("realtime_measurement_stale_wall_s", 1e-3, 60.0),
        realtime_boot_settle_s=n.number("realtime_boot_settle_s", 0.0, 10.0),
        realtime_boot_max_gap_s=n.number("realtime_boot_max_gap_s", 1e-4, 1.0),
        realtime_command_latency_s=n.number("realtime_command_latency_s", 0.0, 1.0),
        fifo_priority=n.integer("fifo_priority", 0, 99),
        realtime_fifo_priority=n.integer("realtime_fifo_priority", 0, 99),
        housekeeping_s=n.number("housekeeping_s", 1e-4, 0.05),
        autostart=n.boolean("autostart"),
        loop_reliability=n.choice("loop_reliability", ("reliable", "best_effort")),
        stop_flush_s=n.number("stop_flush_s", 0.0, 10.0))


def load_controller_node_params(files: Iterable[str | Path] = (), overrides: Mapping | None = None) -> ControllerNodeParams:
    return parse_controller_node_params(load_params([config_path("controller.yaml"), *files], NODE_NAME, overrides))
