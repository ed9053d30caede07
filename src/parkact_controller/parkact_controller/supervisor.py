"""Safety supervisor: watches the measurements and the command, latches faults.

Thesis 6.4 names one protection (current above the rating for too long cuts the motor)
and ch. 8 asks for watchdogs and functional-safety features. Here:

- overcurrent: ``|i| > I_rated`` continuously for ``t_oc`` -> OVERCURRENT;
- thermal: an I^2 t estimate ``E += (i^2 - I_cont^2) dt`` (relaxing below ``I_cont``),
  ``E > limit`` -> OVERTEMPERATURE; unlike a plain timer it remembers repeated bursts;
- stall: ``|V| > V_stall`` while the position moves slower than ``v_stall`` for ``t_stall``;
- position-sensor plausibility: a rail reading, a jump faster than the mechanism, a reading
  frozen while driven hard;
- current-sensor plausibility: beyond the sensor's range (open output reads a rail);
- watchdog on the measurements; shift timeout (checked by the sequencer);
- power loss: full command and no current (the supply is gone), or, spring loaded and
  holding a gear, the drive runner jumping away (the latch released) -> POWER_LOSS.

Faults stay latched until :meth:`reset`. The supervisor never commands motion; it only
says which faults are active.
"""
from __future__ import annotations

import math

from parkact_common.codes import FaultBit

from .params import SupervisorParams


class Supervisor:
    def __init__(self, params: SupervisorParams):
        self.p = params
        #: the winding's temperature as the supervisor estimates it (degC); a fault reset keeps
        #: it: the heat is still in the motor
        self.winding_c = params.thermal_ambient_c
        #: s: a command reaches the bridge up to this late, unreported (0: lockstep; a wall-clock
        #: plant: its command watchdog time). The rules that judge a command by its effect within
        #: milliseconds (no current; a frozen pot) wait this much longer.
        self.command_latency_s = 0.0
        self.reset()

    def reset(self) -> None:
        self.faults = FaultBit.NONE
        self.i2t_a2s = 0.0
        self._oc_since: float | None = None
        self._stall_since: float | None = None
        self._stuck_since: float | None = None
        self._driven_since: float | None = None
        self._open_since: float | None = None
        self._offset_since: float | None = None
        self._driven_sign = 0.0
        self._noi_since: float | None = None
        self._range_since: float | None = None
        self._last_current: float | None = None
        self._last_pos: float | None = None
        self._last_pos_t: float | None = None
        self._hold_ref: float | None = None
        self.reason = ""

    def trip(self, bit: FaultBit, reason: str) -> None:
        if not self.faults & bit:
            self.faults |= bit
            self.reason = reason

    def _timer(self, attr: str, cond: bool, t: float, limit: float) -> bool:
        since = getattr(self, attr)
        if not cond:
            setattr(self, attr, None)
            return False
        if since is None:
            setattr(self, attr, t)
            since = t
        return t - since >= limit - 1e-9

    def _model_resistance_ohm(self) -> float:
        """``stall_model_resistance_ohm`` at the estimated winding temperature (copper)."""
        p = self.p
        return p.stall_model_resistance_ohm * (1.0 + p.thermal_copper_alpha_per_k * (self.winding_c - 20.0))

    def check(self, t_s: float, position_m: float | None, position_stamp_s: float | None,
              current_a: float | None, current_stamp_s: float | None, command_v: float,
              motor_on: bool, holding: bool, dt_s: float, supply_v: float | None = None,
              spring_loading: bool = False, resistance_ohm: float | None = None,
              watchdog_tripped: bool = False) -> FaultBit:
        """Evaluate one control period; returns the latched fault bits. ``dt_s`` is the measured
        interval since the last period. Nothing is integrated over more than the measurement
        timeout of it (what flowed while no sample came is unknown, not the last sample's current),
        and a gap longer than ``max_sample_gap_s`` is a measurement timeout. ``resistance_ohm``: the
        armature's resistance as estimated now (the stuck-sensor rule's stall current |V|/R);
        None: ``stall_model_resistance_ohm`` at the estimated winding temperature.
        ``watchdog_tripped``: the plant's own command watchdog held the bridge as it sampled (the
        commands came late: a host descheduled, a link stalled). The bridge then drives nothing
        whatever ``motor_on`` says, so the rules that read a driven motor's current and motion
        (no current: a broken drive or a lost supply; stalled; a frozen pot) wait until it
        follows the commands again; the shift's timeout still bounds a link that stays stalled.
        (Seen over the MCU emulator on a busy 2-core host: commands 20-110 ms late, the MCU
        braking, and each such gap mid-shift latched a false DRIVE_CIRCUIT 4 ms later.)"""
        p = self.p
        driven = motor_on and not watchdog_tripped
        if dt_s > p.max_sample_gap_s + 1e-9:
            self.trip(FaultBit.MEASUREMENT_TIMEOUT, f"measurements {dt_s * 1e3:.0f} ms apart, more than the "
                                                    f"{p.max_sample_gap_s * 1e3:.0f} ms they may be")
            return self.faults
        # the supply rail measured: lost at once, not after the motor failed to draw current
        # (with the motor off nothing else shows it until the spring has moved the runner)
        if supply_v is not None and math.isfinite(supply_v) and supply_v < p.supply_lost_v:
            self.trip(FaultBit.POWER_LOSS, f"supply measured {supply_v:.2f} V, below {p.supply_lost_v:.1f} V: lost")
        # -- watchdog: a measurement older than the timeout (or never seen)
        for name, stamp in (("position", position_stamp_s), ("current", current_stamp_s)):
            if stamp is None or t_s - stamp > p.measurement_timeout_s:
                if stamp is not None or t_s > p.measurement_timeout_s:
                    self.trip(FaultBit.MEASUREMENT_TIMEOUT,
                              f"no {name} measurement for more than {p.measurement_timeout_s * 1e3:.0f} ms")
        if position_m is not None and not math.isfinite(position_m):
            self.trip(FaultBit.POSITION_SENSOR, "position reading is not a number")
            position_m = None
        if current_a is not None and not math.isfinite(current_a):
            self.trip(FaultBit.CURRENT_SENSOR, "current reading is not a number")
            current_a = None

        # -- current sensor plausibility, overcurrent, I2t
        if current_a is not None:
            if self._timer("_range_since", abs(current_a) > p.current_range_a, t_s, p.current_range_time_s):
                self.trip(FaultBit.CURRENT_SENSOR,
                          f"current reading {current_a:.1f} A beyond the sensor's +-{p.current_range_a:.0f} A")
            if abs(current_a) <= p.current_range_a:
                # spring loading is meant to draw above the rating (thesis 6.4: "so it must be
                # quick"): it has its own time, and the I2t estimate still bounds the heat
                oc_time_s = p.spring_loading_overcurrent_time_s if spring_loading else p.overcurrent_time_s
                if self._timer("_oc_since", abs(current_a) > p.rated_current_a, t_s, oc_time_s):
                    self.trip(FaultBit.OVERCURRENT, f"|i| above {p.rated_current_a:.1f} A for {oc_time_s * 1e3:.0f} ms"
                              + (" of spring loading" if spring_loading else ""))
                heat = current_a * current_a - p.continuous_current_a ** 2
                seen_s = min(dt_s, p.measurement_timeout_s)
                if heat > 0.0:
                    self.i2t_a2s += heat * seen_s
                else:
                    self.i2t_a2s = max(0.0, self.i2t_a2s - p.i2t_cooling_per_s * self.i2t_a2s * seen_s)
                if self.i2t_a2s > p.i2t_limit_a2s:
                    self.trip(FaultBit.OVERTEMPERATURE, f"I2t estimate {self.i2t_a2s:.1f} A2s above its limit")
                # the winding's own heat, the plant's lumped model (parkact_plant.thermal) run on the
                # measured current from an assumed worst ambient: the I2t alone tripped after 20
                # back-to-back shifts with the winding 2 K warm, and never at 85 degC with it at 121 degC
                r_ohm = self._model_resistance_ohm()
                steady_c = p.thermal_ambient_c + current_a * current_a * r_ohm * p.thermal_resistance_k_per_w
                self.winding_c = steady_c + (self.winding_c - steady_c) * math.exp(-seen_s / p.thermal_time_constant_s)
                if self.winding_c > p.winding_trip_c:
                    self.trip(FaultBit.OVERTEMPERATURE, f"winding estimated at {self.winding_c:.0f} degC, above "
                                                        f"{p.winding_trip_c:.0f} degC")
                # a full command and no current: with the supply measured present, the motor or
                # the bridge is open or shorted; without a supply measurement, the supply is lost
                no_current = driven and abs(command_v) > p.power_loss_voltage_v and abs(current_a) < p.power_loss_current_a
                if self._timer("_noi_since", no_current, t_s, p.power_loss_time_s + self.command_latency_s):
                    if supply_v is not None and math.isfinite(supply_v) and supply_v >= p.supply_min_drive_v:
                        self.trip(FaultBit.DRIVE_CIRCUIT, f"full voltage commanded and no current with the supply at "
                                                          f"{supply_v:.1f} V: motor or bridge open or shorted")
                    else:
                        self.trip(FaultBit.POWER_LOSS, "full voltage commanded and no current: supply lost")
                # the bridge open a while, the freewheel current gone: what the sensor still reads
                # is its own offset (checked before any other fault: a back-driven motor's
                # current after a release is real)
                resting = self._timer("_open_since", not motor_on, t_s, p.current_rest_settle_s)
                if self._timer("_offset_since", resting and not self.faults and abs(current_a) > p.current_rest_max_a,
                               t_s, p.current_rest_time_s):
                    self.trip(FaultBit.CURRENT_SENSOR, f"current reads {current_a:.2f} A with the bridge open: "
                                                       f"the sensor's zero is off")

        # -- position sensor plausibility, stall, spring release
        if position_m is not None:
            lo = p.position_sensor_min_m + p.position_rail_margin_m
            hi = p.position_sensor_max_m - p.position_rail_margin_m
            at_rail = position_m <= lo or position_m >= hi
            if at_rail:
                self.trip(FaultBit.POSITION_SENSOR, f"position reading {position_m * 1e3:.2f} mm at a rail of the pot")
            elif self._last_pos is not None and position_stamp_s != self._last_pos_t:
                dt_meas = max(position_stamp_s - self._last_pos_t, dt_s)
                speed = abs(position_m - self._last_pos) / dt_meas
                if speed > p.max_speed_m_s:
                    self.trip(FaultBit.POSITION_SENSOR,
                              f"position moved {speed:.2f} m/s, faster than the mechanism can")
                sign = math.copysign(1.0, command_v) if driven and abs(command_v) > p.stuck_voltage_v else 0.0
                if sign != self._driven_sign:
                    self._driven_sign, self._driven_since = sign, None
                settled = self._timer("_driven_since", sign != 0.0, t_s, p.stuck_settle_s + self.command_latency_s)
                frozen = position_m == self._last_pos
                # a blocked actuator draws near |V|/R; one that turns (back-emf) much less, and
                # less and less as it speeds up. A current still rising is the electrical
                # transient (L/R, up to ~5 ms with the filtered set): no verdict yet
                rising = (current_a is not None and self._last_current is not None
                          and abs(current_a) > abs(self._last_current) + p.stuck_current_rise_a)
                # ... and some current: a turning motor draws its friction current at least; none
                # at all is a bridge that is not driving (power lost, a watchdog), not a sensor
                # (R moves 1.6x over the range and the motor sets: the chosen set's 0.7 ohm read the
                # warm filtered set, stalled at 6-7 A against the spring, as a frozen pot)
                if resistance_ohm is None:
                    resistance_ohm = self._model_resistance_ohm()
                turning = (current_a is not None and not rising and p.power_loss_current_a < abs(current_a) <
                           p.stuck_current_fraction * abs(command_v) / resistance_ohm)
                if self._timer("_stuck_since", settled and frozen and turning, t_s, p.stuck_time_s):
                    self.trip(FaultBit.POSITION_SENSOR, "position reading frozen while the motor turns")
                if not frozen:
                    self._stuck_since = None
                slow = driven and abs(command_v) > p.stall_voltage_v and speed < p.stall_speed_m_s
                if self._timer("_stall_since", slow, t_s, p.stall_time_s):
                    self.trip(FaultBit.STALL, "high command and no motion")
            if holding and not at_rail:          # a rail reading is a sensor fault, not a release
                if self._hold_ref is None:
                    self._hold_ref = position_m
                elif abs(position_m - self._hold_ref) > p.release_jump_m:
                    self.trip(FaultBit.POWER_LOSS, "runner left its position with the motor off: spring released")
            else:
                self._hold_ref = None
            if position_stamp_s != self._last_pos_t:
                self._last_pos = position_m
                self._last_pos_t = position_stamp_s
        if current_a is not None:
            self._last_current = current_a
        return self.faults
