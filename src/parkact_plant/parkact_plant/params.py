"""Typed, validated plant parameters, read from ``config/plant.yaml`` (ROS 2 params format).

Every number of the model lives in that file; this module gives it names with units,
checks ranges (errors name the parameter) and derives the composite constants of the
thesis, e.g. ``tr_tot = R_sn / i_gear`` (3.2) and ``C = R_sn / (i_gear eta_sn eta_gear)``
(eq. 3.8).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping

from parkact_common.config import config_path
from parkact_common.params_io import ParameterError, Reader, load_params

from .gearbox import GearboxProfile, no_load, profile_from_params
from .thermal import ThermalParams

NODE_NAME = "plant"


@dataclass(frozen=True)
class MotorParams:
    resistance_ohm: float
    inductance_h: float
    torque_constant_nm_per_a: float
    inertia_kg_m2: float
    viscous_nm_s_per_rad: float
    no_load_current_a: float

    @property
    def tau_electrical_s(self) -> float:
        """tau_a = L / R (eq. 3.3)."""
        return self.inductance_h / self.resistance_ohm

    @property
    def tau_mechanical_s(self) -> float:
        """tau_m = R J / (kt kv) (eq. 3.3)."""
        return self.resistance_ohm * self.inertia_kg_m2 / self.torque_constant_nm_per_a ** 2


@dataclass(frozen=True)
class TransmissionParams:
    gear_ratio: float
    gear_efficiency: float
    screw_lead_m_per_rad: float
    screw_efficiency: float
    drive_runner_min_m: float
    drive_runner_max_m: float

    @property
    def ratio_m_per_rad(self) -> float:
        """tr_tot = R_sn / i_gear, runner metres per motor radian (3.2)."""
        return self.screw_lead_m_per_rad / self.gear_ratio

    @property
    def efficiency(self) -> float:
        return self.gear_efficiency * self.screw_efficiency

    @property
    def drive_coefficient_m(self) -> float:
        """C = R_sn / (i_gear eta_sn eta_gear): runner force -> motor torque, motor driving (eq. 3.8)."""
        return self.ratio_m_per_rad / self.efficiency

    @property
    def backdrive_coefficient_m(self) -> float:
        """Runner force -> motor torque when the load drives the motor: R_sn eta_sn eta_gear / i_gear."""
        return self.ratio_m_per_rad * self.efficiency


@dataclass(frozen=True)
class RunnerParams:
    drive_runner_mass_kg: float
    cable_runner_mass_kg: float
    friction_static_nm: float
    friction_dynamic_nm: float
    cable_friction_static_n: float
    cable_friction_dynamic_n: float
    stopped_speed_rad_s: float
    cable_stopped_speed_m_s: float


@dataclass(frozen=True)
class SpringParams:
    stiffness_n_per_m: float
    preload_m: float
    loading_stroke_m: float

    def force_n(self, compression_m: float) -> float:
        """F_el = k_el (x0 + delta) (3.3.2) for delta > 0; the cage holds the preload at 0."""
        return self.stiffness_n_per_m * (self.preload_m + compression_m) if compression_m > 0 else 0.0


@dataclass(frozen=True)
class LatchParams:
    release_delay_s: float
    capture_gap_m: float
    magnet_dropout_v: float      # the holding magnet lets go with its supply below this


@dataclass(frozen=True)
class FaultLevels:
    """How hard the operating range's injected faults strike (``fault_levels``)."""

    undervoltage_v: float
    crank_dip_v: float
    crank_dip_s: float
    overvoltage_v: float
    current_offset_a: float
    position_offset_m: float
    position_noise_m: float
    position_noise_s: float
    position_drift_m_per_s: float


@dataclass(frozen=True)
class BridgeParams:
    supply_voltage_v: float
    pwm_frequency_hz: float
    mode: str
    switching_substeps_per_period: int
    averaged_substep_s: float
    diode_drop_v: float
    undervoltage_v: float
    command_tolerance_frac: float


@dataclass(frozen=True)
class PositionSensorParams:
    stroke_m: float
    zero_offset_m: float
    adc_bits: int
    noise_std_m: float

    @property
    def resolution_m(self) -> float:
        return self.stroke_m / (2 ** self.adc_bits - 1)


@dataclass(frozen=True)
class CurrentSensorParams:
    range_a: float
    sensitivity_v_per_a: float
    zero_v: float
    adc_reference_v: float
    adc_bits: int
    gain_error: float
    noise_std_a: float
    offset_a: float = 0.0


@dataclass(frozen=True)
class SupplySensorParams:
    divider_ratio: float
    adc_reference_v: float
    adc_bits: int
    noise_std_v: float


@dataclass(frozen=True)
class PlantParams:
    motor: MotorParams
    transmission: TransmissionParams
    runners: RunnerParams
    spring: SpringParams
    latch: LatchParams
    bridge: BridgeParams
    position_sensor: PositionSensorParams
    current_sensor: CurrentSensorParams
    supply_sensor: SupplySensorParams
    thermal: ThermalParams
    fault_levels: FaultLevels
    not_p_position_m: float
    gearbox: GearboxProfile
    initial_spring_loaded: bool
    initial_cable_position_m: float
    initial_supply_v: float
    seed: int
    raw: Mapping = field(repr=False, compare=False, default_factory=dict)

    def with_overrides(self, overrides: Mapping) -> "PlantParams":
        """A copy with some nested values replaced (validated again)."""
        from parkact_common.params_io import deep_merge
        return parse_plant_params(deep_merge(self.raw, overrides))


def _group(reader: Reader, name: str, ranges: Mapping[str, tuple[float, float]]) -> dict:
    """The values of group ``name``, each within its plausibility range ``(lo, hi)``.

    A zero ``lo`` is open (the value must be positive) for the keys in ``_POSITIVE``. The ranges
    bound the space the core is built for: far beyond a park actuator's (a 1e200 gear ratio)
    the model's arithmetic overflows, so such a value is refused by name, not simulated.
    """
    sub = reader.sub(name)
    return {key: sub.number(key, lo, hi, lo_open=(lo == 0.0 and key in _POSITIVE)) for key, (lo, hi) in ranges.items()}


# keys whose range starts at an open zero: a divisor or a time constant
_POSITIVE = frozenset({
    "resistance_ohm", "inductance_h", "torque_constant_nm_per_a", "inertia_kg_m2", "gear_ratio",
    "gear_efficiency", "screw_lead_m_per_rad", "screw_efficiency", "cable_runner_mass_kg",
    "stopped_speed_rad_s", "cable_stopped_speed_m_s", "stiffness_n_per_m", "loading_stroke_m"})


def parse_plant_params(raw: Mapping) -> PlantParams:
    """Validate a nested parameter dict (the ``ros__parameters`` of the plant)."""
    r = Reader(raw)
    m = _group(r, "motor", {
        "resistance_ohm": (1e-3, 100.0), "inductance_h": (1e-7, 1.0), "torque_constant_nm_per_a": (1e-4, 10.0),
        "inertia_kg_m2": (1e-9, 1.0), "viscous_nm_s_per_rad": (0.0, 1.0), "no_load_current_a": (0.0, 50.0)})
    motor = MotorParams(**m)
    t = _group(r, "transmission", {
        "gear_ratio": (0.01, 1e4), "gear_efficiency": (0.0, 1.0), "screw_lead_m_per_rad": (1e-6, 0.1),
        "screw_efficiency": (0.0, 1.0), "drive_runner_min_m": (-10.0, 10.0), "drive_runner_max_m": (-10.0, 10.0)})
    transmission = TransmissionParams(**t)
    if transmission.drive_runner_max_m <= transmission.drive_runner_min_m:
        raise ParameterError("parameter 'transmission.drive_runner_max_m' must exceed 'transmission.drive_runner_min_m'")
    ru = _group(r, "runners", {
        "drive_runner_mass_kg": (0.0, 100.0), "cable_runner_mass_kg": (1e-4, 100.0), "friction_static_nm": (0.0, 1e3),
        "friction_dynamic_nm": (0.0, 1e3), "cable_friction_static_n": (0.0, 1e4), "cable_friction_dynamic_n": (0.0, 1e4),
        "stopped_speed_rad_s": (1e-6, 100.0), "cable_stopped_speed_m_s": (1e-8, 1.0)})
    runners = RunnerParams(**ru)
    if runners.friction_dynamic_nm > runners.friction_static_nm:
        raise ParameterError("parameter 'runners.friction_dynamic_nm' exceeds 'runners.friction_static_nm' (mu_d < mu_s, 3.3.1)")
    if runners.cable_friction_dynamic_n > runners.cable_friction_static_n:
        raise ParameterError("parameter 'runners.cable_friction_dynamic_n' exceeds 'runners.cable_friction_static_n'")
    sp = _group(r, "spring", {
        "stiffness_n_per_m": (1e-3, 1e7), "preload_m": (0.0, 1.0), "loading_stroke_m": (1e-5, 1.0)})
    spring = SpringParams(**sp)
    la = _group(r, "latch", {
        "release_delay_s": (0.0, 10.0),
        "capture_gap_m": (0.0, 0.1), "magnet_dropout_v": (0.0, 100.0)})
    latch = LatchParams(**la)

    b = r.sub("bridge")
    bridge = BridgeParams(
        supply_voltage_v=b.number("supply_voltage_v", 0.0, 100.0, lo_open=True),
        pwm_frequency_hz=b.number("pwm_frequency_hz", 100.0, 200e3),
        mode=b.choice("mode", ("averaged", "switching")),
        switching_substeps_per_period=b.integer("switching_substeps_per_period", 4, 10000),
        averaged_substep_s=b.number("averaged_substep_s", 1e-7, 1e-3),
        diode_drop_v=b.number("diode_drop_v", 0.0, 5.0),
        undervoltage_v=b.number("undervoltage_v", 0.0, 100.0),
        command_tolerance_frac=b.number("command_tolerance_frac", 0.0, 0.5),
    )

    ps = r.sub("position_sensor")
    position_sensor = PositionSensorParams(
        stroke_m=ps.number("stroke_m", 1e-4, 20.0), zero_offset_m=ps.number("zero_offset_m", -10.0, 10.0),
        adc_bits=ps.integer("adc_bits", 4, 24), noise_std_m=ps.number("noise_std_m", 0.0, 0.01))
    cs = r.sub("current_sensor")
    current_sensor = CurrentSensorParams(
        range_a=cs.number("range_a", 0.01, 1e4), sensitivity_v_per_a=cs.number("sensitivity_v_per_a", 1e-5, 100.0),
        zero_v=cs.number("zero_v", 0.0, 100.0), adc_reference_v=cs.number("adc_reference_v", 0.01, 100.0),
        adc_bits=cs.integer("adc_bits", 4, 24), gain_error=cs.number("gain_error", -0.5, 0.5),
        noise_std_a=cs.number("noise_std_a", 0.0, 100.0), offset_a=cs.number("offset_a", -5.0, 5.0))

    ss = r.sub("supply_sensor")
    supply_sensor = SupplySensorParams(
        divider_ratio=ss.fraction("divider_ratio"), adc_reference_v=ss.number("adc_reference_v", 0.01, 100.0),
        adc_bits=ss.integer("adc_bits", 4, 24), noise_std_v=ss.number("noise_std_v", 0.0, 10.0))

    th = r.sub("thermal")
    edges = th.numbers("cold_friction_below_c")
    factors = th.numbers("cold_friction_factor")
    if len(edges) != len(factors) or edges != sorted(edges) or not all(0.1 <= f <= 10.0 for f in factors):
        raise ParameterError("parameter 'thermal.cold_friction_below_c'/'cold_friction_factor': one factor in "
                             "[0.1, 10] per band edge, the edges ascending")
    thermal = ThermalParams(
        ambient_c=th.number("ambient_c", -60.0, 150.0),
        copper_alpha_per_k=th.number("copper_alpha_per_k", 0.0, 0.01),
        magnet_kt_coeff_per_k=th.number("magnet_kt_coeff_per_k", -0.005, 0.0),
        cold_friction_below_c=tuple(edges), cold_friction_factor=tuple(factors),
        winding_resistance_k_per_w=th.number("winding_resistance_k_per_w", 0.1, 1000.0),
        winding_time_constant_s=th.number("winding_time_constant_s", 0.1, 1e5),
        winding_limit_c=th.number("winding_limit_c", 20.0, 300.0))

    fault_levels = FaultLevels(**_group(r, "fault_levels", {
        "undervoltage_v": (0.0, 100.0), "crank_dip_v": (0.0, 100.0), "crank_dip_s": (1e-3, 10.0),
        "overvoltage_v": (0.0, 100.0), "current_offset_a": (-100.0, 100.0), "position_offset_m": (-0.1, 0.1),
        "position_noise_m": (0.0, 0.1), "position_noise_s": (1e-3, 10.0),
        "position_drift_m_per_s": (-1.0, 1.0)}))

    not_p = r.sub("cable").number("not_p_position_m", 0.0, 1.0, lo_open=True)
    pot_lo = position_sensor.zero_offset_m
    pot_hi = pot_lo + position_sensor.stroke_m
    if transmission.drive_runner_min_m < pot_lo or transmission.drive_runner_max_m > pot_hi:
        raise ParameterError(
            f"parameter 'transmission.drive_runner_max_m'/'drive_runner_min_m': the screw travel "
            f"[{transmission.drive_runner_min_m:g}, {transmission.drive_runner_max_m:g}] m goes beyond the "
            f"potentiometer's [{pot_lo:g}, {pot_hi:g}] m (position_sensor.stroke_m, zero_offset_m)")
    if not_p + spring.loading_stroke_m > transmission.drive_runner_max_m:
        raise ParameterError(
            "parameter 'transmission.drive_runner_max_m' is below cable.not_p_position_m + spring.loading_stroke_m: "
            "the spring could not expand from not-P")

    name = r.sub("load").raw("gearbox")
    if name in (None, "none"):
        gearbox = no_load()
    else:
        boxes = r.sub("gearboxes")
        if not isinstance(name, str) or not boxes.has(name):
            raise ParameterError(
                f"parameter 'load.gearbox' = {name!r} names no table under 'gearboxes' ({', '.join(boxes.keys())})")
        gearbox = profile_from_params(name, boxes.sub(name))
        scale = r.sub("load").number("gearbox_scale", 0.0, 10.0)
        if scale != 1.0:
            gearbox = dataclasses.replace(gearbox, increasing_force_n=gearbox.increasing_force_n * scale,
                                          decreasing_force_n=gearbox.decreasing_force_n * scale)

    ini = r.sub("initial")
    seed = r.integer("seed", 0, 2 ** 31 - 1)
    return PlantParams(
        motor=motor, transmission=transmission, runners=runners, spring=spring, latch=latch,
        bridge=bridge, position_sensor=position_sensor, current_sensor=current_sensor, supply_sensor=supply_sensor,
        thermal=thermal, fault_levels=fault_levels, not_p_position_m=not_p, gearbox=gearbox,
        initial_spring_loaded=ini.boolean("spring_loaded"),
        initial_cable_position_m=ini.number("cable_position_m", 0.0, not_p),
        initial_supply_v=ini.number("supply_v", 0.0, 100.0),
        seed=seed, raw=dict(raw))


def load_plant_params(files: Iterable[str | Path] = (), overrides: Mapping | None = None) -> PlantParams:
    """Read ``config/plant.yaml`` then ``files`` (e.g. a preset), then ``overrides``."""
    return parse_plant_params(load_params([config_path("plant.yaml"), *files], NODE_NAME, overrides))


WATCHDOG_REACTIONS = ("brake", "open")


@dataclass(frozen=True)
class WatchdogParams:
    """The MCU's command watchdog (``parkact_plant.driver``): ``command_timeout_s`` of plant time
    without a command, then ``reaction`` (brake for ``brake_s``, then open; or open at once)."""

    command_timeout_s: float
    reaction: str
    brake_s: float


@dataclass(frozen=True)
class PlantNodeParams:
    """The plant node's own parameters (``node.*``): timing and the ROS adapter, not physics."""

    timing: str
    control_period_s: float
    real_time_factor: float
    pacing_max_lag_s: float
    watchdog: WatchdogParams
    lockstep_idle_s: float
    recorder_lead_s: float
    recorder_give_up_s: float
    housekeeping_s: float
    realtime_fifo_priority: int
    realtime_rest_s: float
    realtime_final_approach_s: float
    realtime_stats_after_s: float
    diagnostics_period_s: float
    truth_every_n: int
    autostart: bool
    loop_figures_file: str
    loop_reliability: str
    stop_flush_s: float


TIMINGS = ("lockstep", "realtime")


def parse_plant_node_params(raw: Mapping, control_period_s: float) -> PlantNodeParams:
    """The ``node`` group of the plant's parameters, validated; ``control_period_s`` is the
    controller's (the plant steps once per control period)."""
    if not 0.0 < control_period_s <= 0.1:
        raise ParameterError(f"parameter 'control_period_s' = {control_period_s} outside (0, 0.1] s")
    n = Reader(raw).sub("node")
    figures = n.raw("loop_figures_file")
    if not isinstance(figures, str):
        raise ParameterError("parameter 'node.loop_figures_file' must be a string (a path, or empty)")
    return PlantNodeParams(
        timing=n.choice("timing", TIMINGS),
        control_period_s=control_period_s,
        real_time_factor=n.number("real_time_factor", 0.0, 1000.0),
        pacing_max_lag_s=n.number("pacing_max_lag_s", 1e-3, 10.0),
        watchdog=WatchdogParams(command_timeout_s=n.number("command_timeout_s", 1e-4, 10.0),
                                reaction=n.choice("watchdog_reaction", WATCHDOG_REACTIONS),
                                brake_s=n.number("watchdog_brake_s", 0.0, 10.0)),
        lockstep_idle_s=n.number("lockstep_idle_s", 0.01, 60.0),
        recorder_lead_s=n.number("recorder_lead_s", 2 * control_period_s, 0.09),
        recorder_give_up_s=n.number("recorder_give_up_s", 0.01, 600.0),
        housekeeping_s=n.number("housekeeping_s", 1e-4, 0.05),
        realtime_fifo_priority=n.integer("realtime_fifo_priority", 0, 99),
        realtime_rest_s=n.number("realtime_rest_s", 1e-5, 0.5 * control_period_s),
        realtime_final_approach_s=n.number("realtime_final_approach_s", 0.0, 0.1 * control_period_s),
        realtime_stats_after_s=n.number("realtime_stats_after_s", 0.0, 60.0),
        diagnostics_period_s=n.number("diagnostics_period_s", 0.05, 60.0),
        truth_every_n=n.integer("truth_every_n", 1, 1000),
        autostart=n.boolean("autostart"),
        loop_figures_file=figures,
        loop_reliability=n.choice("loop_reliability", ("reliable", "best_effort")),
        stop_flush_s=n.number("stop_flush_s", 0.0, 10.0))


def load_plant_node_params(files: Iterable[str | Path] = (), overrides: Mapping | None = None) -> PlantNodeParams:
    """The plant node's own parameters from ``config/plant.yaml`` (then ``files``, ``overrides``),
    with the controller's period, as the node reads them."""
    raw = load_params([config_path("plant.yaml"), *files], NODE_NAME, overrides)
    period = raw.get("control_period_s", load_params([config_path("controller.yaml")], "controller")["control_period_s"])
    return parse_plant_node_params(raw, float(period))
