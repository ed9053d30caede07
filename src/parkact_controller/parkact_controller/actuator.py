"""The actuator's controller: sequencing, PI position control and the supervisor, no ROS.

States (``ActuatorStatus``): BOOT -> SPRING_LOADING (drive the runner to 0 until the latch
holds) -> READY in P -> SHIFTING -> READY in not-P -> ... ; FAULT and EMERGENCY latch until
:meth:`ActuatorController.reset`. EMERGENCY is the spring's return to P: on a supply loss, and
when a move out of P loses its drive (an open drive circuit, a bridge shut off by undervoltage)
and nothing could stop the runner coasting on; the command then releases the latch. Thesis 2.2
(operating sequence), 6.4 (tuning per condition, stop condition, overcurrent).

Call :meth:`update` once per control period with the latest measurements; it returns the
motor command. :meth:`request` takes the driver's gear requests.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from parkact_common.codes import FaultBit, Gear, State, check_requested_gear, fault_names

from .armature_estimate import ArmatureEstimator
from .braking_curve import BrakingCurve
from .params import ControllerParams
from .pid import Pid
from .profile import TrapezoidalProfile
from .supervisor import Supervisor


@dataclass(frozen=True)
class Command:
    voltage_v: float
    enable: bool
    release_latch: bool = False         # the magnet's supply cut: the spring returns the cable to P


@dataclass(frozen=True)
class Status:
    state: State
    gear: Gear
    target_gear: Gear
    spring_loaded: bool
    faults: FaultBit
    message: str
    position_m: float
    target_position_m: float
    voltage_v: float
    #: s, when ``state`` was entered (the time of the call that changed it): a status that
    #: arrives after others were lost still dates its state (a shift's duration, exact)
    state_since_s: float = 0.0


OFF = Command(0.0, False)
#: the bridge's low sides on: the armature shorted, back-emf brakes the motor (no supply drawn)
BRAKE = Command(0.0, True)
#: the bridge open and the latch let go (EMERGENCY)
RELEASE = Command(0.0, False, True)


def move_class(start: Gear, target: Gear) -> str:
    """The gain set of a shift from ``start`` to ``target``.

    Into P (``not_p_to_p``): it ends on P's stop, so its gains are stiff. Out of P
    (``p_to_not_p``): it leaves the latch's runner and lands in a detent, damped. Between two
    gears neither of which is P (``gear_to_gear``, P/R/N/D): a detent at each end, from rest
    in one (the stiff set overshot D -> N by 10 % of the stroke and oscillated).
    """
    if target == Gear.P:
        return "not_p_to_p"
    if start in (Gear.P, Gear.UNKNOWN):
        return "p_to_not_p"
    return "gear_to_gear"


class ActuatorController:
    def __init__(self, params: ControllerParams):
        self.p = params
        self.supervisor = Supervisor(params.supervisor)
        self.pid = Pid(params.gains["spring_loading"], params.supply_voltage_v, params.anti_windup,
                       params.tracking_gain_per_s, params.integral_limit_v, params.derivative_filter_s)
        #: the armature as it is now (R, L, k_e), learnt while the motor is driven
        self.armature = ArmatureEstimator(params.estimator)
        self.braking = BrakingCurve(params.braking_curve)
        #: gear requests waiting for their time: (at_s, gear, source), sorted
        self.pending: list[tuple[float, int, str]] = []
        #: what the requests applied in the last :meth:`update` got: (accepted, text)
        self.decisions: list[tuple[bool, str]] = []
        self._t_s = 0.0                       # the time of the call under way (dates a state change)
        self._state = State.BOOT
        self.state_since_s = 0.0
        self._init_state()

    @property
    def state(self) -> State:
        return self._state

    @state.setter
    def state(self, state: State) -> None:
        if state != self._state:
            self._state = state
            self.state_since_s = self._t_s

    def retune(self, params: ControllerParams) -> None:
        """Take new parameters at once (``ros2 param set``; validated by the caller): limits,
        tolerances and the supervisor's thresholds from the next period on; gains and reference
        limits from the next shift (the one under way keeps its own, bumpless). The control
        period and the supply are fixed for the node's life (read-only parameters)."""
        self.p = params
        self.supervisor.p = params.supervisor
        self.pid.set_limits(params.supply_voltage_v, params.anti_windup, params.tracking_gain_per_s,
                            params.integral_limit_v, params.derivative_filter_s)
        self.braking = BrakingCurve(params.braking_curve)
        if params.estimator != self.armature.p:
            self.armature = ArmatureEstimator(params.estimator)      # a new prior: learnt afresh

    # ------------------------------------------------------------------ request queue
    def schedule(self, gear: int, at_s: float, source: str = "") -> None:
        """A gear request to apply at time ``at_s`` (0 or past: at the next period): a
        scenario hands its requests over before the run, each lands on an exact period."""
        self.pending.append((at_s, int(gear), source))
        self.pending.sort(key=lambda p: p[0])

    def _apply_due(self, t_s: float) -> None:
        self.decisions = []
        while self.pending and self.pending[0][0] <= t_s + 1e-9:
            _, gear, source = self.pending.pop(0)
            ok, why = self.request(gear, t_s)
            if not ok:
                self.message = why
            self.decisions.append((ok, f"gear {gear} from {source or '?'}: {why}"))

    def _init_state(self):
        # the adapter holds BOOT (no spring loading) while the measurements' transport is not
        # steady yet (a wall-clock plant just started); the core itself never sets it
        self.hold_boot = getattr(self, "hold_boot", False)
        self.state = State.BOOT
        self.spring_loaded = False
        self._message_before_wait: str | None = None
        self._resumes: list[float] = []       # times control resumed at rest (a drifting reading)
        self._correct_since = 0.0
        self.gear = Gear.UNKNOWN
        self.target_gear = Gear.P
        self.target_m = self.p.spring_loaded_m
        self.message = "booting: waiting for measurements"
        self.command = OFF
        self.position_m = math.nan
        self._fault_t: float | None = None
        self._current_a: float | None = None
        self._limit_scale = 1.0
        self._t_last: float | None = None
        self._phase_start = 0.0
        self._in_band_since: float | None = None
        self._recent: deque = deque()       # (t, distance on the approach side) in the band, the last creep_window_s
        self._approach_sign = 1.0           # the side of the target the move came from
        self._confirm_since: float | None = None
        self._confirm_ref = 0.0
        self._attempt = 0
        self._leaving_p = False             # the running shift started in P (its undoing is the spring's)
        self._release = False               # EMERGENCY by a lost drive: the latch is let go
        self._correcting = False
        self._profile: TrapezoidalProfile | None = None
        self._law = "pid"
        self._speed_m_s = 0.0
        self._last_r: float | None = None
        self.events: list[tuple[float, str]] = []

    # ------------------------------------------------------------------ requests
    def request(self, gear, t_s: float = 0.0) -> tuple[bool, str]:
        """Ask for a gear. Returns (accepted, reason). Never moves anything by itself."""
        self._t_s = t_s
        gear, why = check_requested_gear(gear, self.p.gears)
        if gear is None:
            return False, why
        if self.state == State.EMERGENCY:
            return False, (f"refused: EMERGENCY ({fault_names(self.supervisor.faults)}: the latch let go, the "
                           "spring returns the cable to P); reset first")
        if self.state == State.FAULT:
            return False, f"refused: FAULT {fault_names(self.supervisor.faults)}; reset first"
        if self.state in (State.BOOT, State.SPRING_LOADING):
            if gear == Gear.P:
                self.target_gear = Gear.P
                return True, "accepted: the cable is held at P while the spring loads"
            return False, "refused: spring loading in progress"
        if self.state == State.READY and gear == self.gear and gear == self.target_gear:
            return True, f"accepted: already in {gear.name}"
        self._start_shift(gear, t_s)
        return True, f"accepted: shifting to {gear.name}"

    def _start_shift(self, gear: Gear, t_s: float):
        p = self.p
        self.target_gear = gear
        self.target_m = p.gear_positions_m[gear]
        if p.load_profile == "test_gearbox":
            cond = "test_gearbox"
        else:
            start = self.gear
            if start == Gear.UNKNOWN and math.isfinite(self.position_m):
                # between gears (a shift re-targeted): the move starts from the nearest one
                start = min(p.gears, key=lambda g: abs(p.gear_positions_m[g] - self.position_m))
            cond = move_class(start, gear)
        self._leaving_p = self.spring_loaded and gear != Gear.P and (
            self.gear == Gear.P or (self.state == State.SHIFTING and self._leaving_p))
        self.pid.set_gains(p.gains[cond])
        if self.state != State.SHIFTING:
            self.pid.reset()
        self._profile = None
        self._law = p.laws[cond]
        if self._law == "pid" and p.profile_enabled and math.isfinite(self.position_m):
            self._profile = TrapezoidalProfile(self.position_m, self.target_m, t_s, *p.profiles[cond])
        self.state = State.SHIFTING
        self._phase_start = t_s
        self._in_band_since = None
        self._approach_sign = math.copysign(1.0, self.position_m - self.target_m) \
            if math.isfinite(self.position_m) else 1.0
        self._correcting = False
        self.message = f"shifting to {gear.name} ({cond} gains)" if self._law == "pid" else \
            f"shifting to {gear.name} ({cond}: {self._law.replace('_', ' ')})"
        self._event(t_s, f"shift to {gear.name}")

    def reset(self, t_s: float = 0.0) -> tuple[bool, str]:
        """Clear latched faults and the waiting requests; start again from BOOT (spring loading)."""
        self._t_s = t_s
        was = fault_names(self.supervisor.faults)
        self.pending.clear()
        self.supervisor.reset()
        self.pid.reset()
        self._init_state()
        self._event(t_s, "reset")
        return True, f"reset: cleared {was}; restarting from BOOT"

    def trip(self, bit: FaultBit, reason: str, t_s: float) -> None:
        """Latch a fault the supervisor's own checks do not see (the sequencer's timeouts, a
        watchdog of the ROS layer): FAULT, motor off at once; the brake window of
        ``fault_brake_s`` counts from here."""
        self._t_s = t_s
        if self.supervisor.faults & bit:
            return
        self.supervisor.trip(bit, reason)
        self.state = State.FAULT
        self.message = f"FAULT: {self.supervisor.reason}; motor off"
        self.command = OFF
        self._fault_t = t_s
        self._event(t_s, self.message)

    def _event(self, t_s: float, what: str):
        self.events.append((t_s, what))
        del self.events[:-100]

    # ------------------------------------------------------------------ control period
    def update(self, t_s: float, position_m: float | None, position_stamp_s: float | None,
               current_a: float | None, current_stamp_s: float | None, supply_v: float | None = None,
               watchdog_tripped: bool = False) -> Command:
        """One control period on the latest measurements; returns the command.
        ``watchdog_tripped``: the plant reports its command watchdog held the bridge as it sampled
        (``Current.watchdog_tripped``): the commands did not reach it, and the current and motion
        are not theirs (the supervisor does not read them as a broken drive, the estimator does not
        learn from them)."""
        p = self.p
        self._t_s = t_s
        self._apply_due(t_s)
        dt = 0.0 if self._t_last is None else max(0.0, t_s - self._t_last)
        self._t_last = t_s
        self._observe_armature(t_s, position_m, current_a, supply_v, watchdog_tripped)
        if position_m is not None and math.isfinite(position_m):
            self.position_m = position_m
        self._current_a = current_a if current_a is not None and math.isfinite(current_a) else None
        holding = self.state == State.READY and self.spring_loaded
        faults = self.supervisor.check(t_s, position_m, position_stamp_s, current_a, current_stamp_s,
                                       self.command.voltage_v, self.command.enable, holding,
                                       dt if dt > 0 else p.control_period_s, supply_v,
                                       spring_loading=self.state == State.SPRING_LOADING,
                                       resistance_ohm=self.armature.resistance_ohm,
                                       watchdog_tripped=watchdog_tripped)
        if faults:
            return self._latched(t_s, faults)
        if position_m is None or not math.isfinite(position_m):
            self.command = OFF
            return OFF
        self._update_gear(position_m)
        self._estimate_speed(position_m, dt)
        # the bridge makes its mean voltage from the supply it has: at 9 V the PI saturates at
        # 9 V, so its anti-windup acts where the output really stops (not at the nominal 12 V);
        # at 16 V it may use 16 V
        if supply_v is not None and math.isfinite(supply_v) and supply_v > 0.0:
            off = abs(supply_v - p.supply_voltage_v) > p.supply_saturation_margin_v
            self.pid.set_output_limit(supply_v if off else p.supply_voltage_v)

        if (supply_v is not None and math.isfinite(supply_v) and supply_v < p.supervisor.supply_min_drive_v
                and (self.state in (State.SPRING_LOADING, State.SHIFTING) or self._correcting)):
            # the bridge cannot drive (it shuts off at its undervoltage): wait, motor off, the
            # phase's timeout running; the magnet still holds (the loss is below supply_lost_v).
            # A move out of P cannot wait: the runner coasts on, unbraked (the bridge is off),
            # past not-P; the spring takes it back to P
            if self._drive_lost_leaving_p():
                self.supervisor.trip(FaultBit.UNDERVOLTAGE, (
                    f"supply {supply_v:.1f} V below the {p.supervisor.supply_min_drive_v:.1f} V the bridge drives at "
                    f"while leaving P at {self._speed_m_s * 1e3:.0f} mm/s, nothing to stop the runner"))
                return self._latched(t_s, self.supervisor.faults)
            if self._message_before_wait is None:
                self._message_before_wait = self.message
                self._event(t_s, f"waiting for the supply ({supply_v:.1f} V)")
            self.message = (f"waiting for the supply: {supply_v:.1f} V, below the "
                            f"{p.supervisor.supply_min_drive_v:.1f} V the bridge drives at")
            self.command = OFF
            return OFF
        if self._message_before_wait is not None:
            self.message, self._message_before_wait = self._message_before_wait, None
            self._event(t_s, "supply back: going on")
        if self.state == State.BOOT and self.hold_boot:
            self.message = "booting: waiting for a steady measurement stream"
            self.command = OFF
            return OFF
        if self.state == State.BOOT:
            self.state = State.SPRING_LOADING
            self._attempt = 1
            self._phase_start = t_s
            self.target_m = p.spring_loaded_m
            self.pid.set_gains(p.gains["spring_loading"])
            self.pid.reset()
            self.message = "spring loading"
            self._event(t_s, "spring loading")
        if self.state == State.SPRING_LOADING:
            self.command = self._spring_loading(t_s, position_m, dt)
        elif self.state == State.SHIFTING:
            self.command = self._position_control(t_s, position_m, dt)
            if t_s - self._phase_start > p.supervisor.shift_timeout_s and self.state == State.SHIFTING:
                self.trip(FaultBit.SHIFT_TIMEOUT,
                          f"{self.target_gear.name} not reached in {p.supervisor.shift_timeout_s:.2f} s", t_s)
        elif self.state == State.READY:
            if abs(position_m - self.target_m) > p.resume_band_m or self._correcting:
                if not self._correcting:
                    self._resumes = [t for t in self._resumes if t > t_s - p.resume_window_s] + [t_s]
                    if len(self._resumes) > p.resume_limit:
                        self.trip(FaultBit.POSITION_SENSOR,
                                  f"the reading left its band {len(self._resumes)} times in "
                                  f"{p.resume_window_s:g} s at rest: the pot drifts", t_s)
                        return OFF
                    self._correcting = True
                    self._correct_since = t_s
                    self.pid.reset()
                    self._in_band_since = None
                    self._event(t_s, "position left the band: control resumes")
                elif t_s - self._correct_since > p.correction_max_s:
                    # a 0.5 mm correction takes ~50 ms; one that never ends chases a reading that moves
                    self.trip(FaultBit.POSITION_SENSOR, f"a correction at rest still going after "
                                                        f"{p.correction_max_s:g} s: the pot drifts", t_s)
                    return OFF
                self.command = self._position_control(t_s, position_m, dt)
            else:
                self.command = OFF
        return self.command

    def _latched(self, t_s: float, faults: FaultBit) -> Command:
        """The command while a fault is latched: FAULT brakes the runner where it is, then opens
        the bridge; EMERGENCY (the supply lost, or a move out of P that lost its drive) opens it
        and lets the latch go, the spring turning the cable back to P."""
        p = self.p
        drive_lost = bool(faults & FaultBit.UNDERVOLTAGE) or bool(
            faults & FaultBit.DRIVE_CIRCUIT and self._drive_lost_leaving_p())
        if self.state == State.EMERGENCY or faults & FaultBit.POWER_LOSS or drive_lost:
            # an open drive circuit mid-way out of P cannot brake the runner: it would coast on
            # toward the screw's stop; the spring takes the cable back to P instead. (A supply
            # lost has let the magnet go already: nothing to release.)
            new_state = State.EMERGENCY
            self.spring_loaded = False
            self._release = self._release or drive_lost
        else:
            new_state = State.FAULT
        if self.state != new_state:
            self.state = new_state
            self.message = (f"{new_state.name}: {self.supervisor.reason}; motor off" if new_state == State.FAULT
                            else f"EMERGENCY: {self.supervisor.reason}; motor off"
                                 + (", latch released: the spring returns the cable to P" if self._release else ""))
            self._event(t_s, self.message)
        self.gear = Gear.UNKNOWN if not self.spring_loaded else self.gear
        if self._fault_t is None:
            self._fault_t = t_s
        # a fault stops the runner where it is (brake), an emergency lets the spring turn it back
        braking = new_state == State.FAULT and t_s - self._fault_t < p.supervisor.fault_brake_s - 1e-9
        self.command = RELEASE if self._release else BRAKE if braking else OFF
        return self.command

    def _drive_lost_leaving_p(self) -> bool:
        """A shift out of P is under way, the latch holding: losing the drive now leaves the
        runner coasting out of P with nothing to stop it."""
        return self.state == State.SHIFTING and self._leaving_p and self.spring_loaded

    def _observe_armature(self, t_s: float, position_m, current_a, supply_v, watchdog_tripped: bool) -> None:
        """The estimator gets the period the last command was applied over (an open bridge's
        terminal voltage is not known, nor a bridge the plant's watchdog held: nothing to learn)."""
        applied_v = None
        if self.command.enable and not watchdog_tripped:
            bound = supply_v if supply_v is not None and math.isfinite(supply_v) and supply_v > 0.0 \
                else self.p.supply_voltage_v
            applied_v = max(-bound, min(bound, self.command.voltage_v))
        self.armature.observe(t_s, position_m, current_a, applied_v)

    def _estimate_speed(self, r: float, dt: float):
        if self._last_r is not None and dt > 0.0:
            alpha = dt / (self.p.speed_filter_s + dt)
            self._speed_m_s += alpha * ((r - self._last_r) / dt - self._speed_m_s)
        self._last_r = r

    def _limit_current(self, u: float, dt_s: float) -> float:
        """Clamp the voltage so that |V - E| <= R_lim I_lim, E the estimated back-emf.

        R_lim and E's constant are the armature as estimated now (:attr:`armature`; before it
        learnt anything, its prior: ``current_limit``'s values). A measured current above the limit still
        scales R_lim down by I_lim / |i| at once (never below ``min_resistance_ohm``, the
        datasheet's 0.32 ohm of thesis 5.1), recovering at ``recovery_per_s`` while the
        current stays below: the estimate follows in tens of periods, an inrush in one.
        """
        p = self.p
        a = self.armature
        r_ohm = a.resistance_ohm
        floor = p.limiter_min_resistance_ohm / r_ohm
        i = self._current_a
        if i is not None and abs(i) > p.current_limit_a:
            self._limit_scale = max(floor, self._limit_scale * p.current_limit_a / abs(i))
        else:
            self._limit_scale = min(1.0, self._limit_scale + p.limiter_recovery_per_s * dt_s)
        emf = a.back_emf_v_s_per_m * self._speed_m_s
        span = self._limit_scale * r_ohm * p.current_limit_a
        return min(max(u, emf - span), emf + span)

    def _update_gear(self, r: float):
        p = self.p
        if not self.spring_loaded:
            self.gear = Gear.UNKNOWN
            return
        if len(p.gears) > 2:
            self._update_gear_of_many(r)
            return
        if self.gear == Gear.P:
            if r > p.p_leave_m:
                self.gear = Gear.UNKNOWN
        elif self.gear == Gear.NOT_P:
            if r < p.not_p_leave_m:
                self.gear = Gear.UNKNOWN
        if self.gear == Gear.UNKNOWN:
            if r < p.p_enter_m:
                self.gear = Gear.P
            elif r > p.not_p_enter_m:
                self.gear = Gear.NOT_P

    def _update_gear_of_many(self, r: float):
        """P, R, N, D: in a gear within ``gear_enter_m`` of its position (P: below p_enter_m),
        out of it beyond ``gear_leave_m`` (P: above p_leave_m); between: UNKNOWN."""
        p = self.p
        if self.gear == Gear.P and r > p.p_leave_m:
            self.gear = Gear.UNKNOWN
        elif self.gear not in (Gear.P, Gear.UNKNOWN) and abs(r - p.gear_positions_m[self.gear]) > p.gear_leave_m:
            self.gear = Gear.UNKNOWN
        if self.gear == Gear.UNKNOWN:
            if r < p.p_enter_m:
                self.gear = Gear.P
            else:
                for g in p.gears:
                    if g != Gear.P and abs(r - p.gear_positions_m[g]) < p.gear_enter_m:
                        self.gear = g

    def _position_control(self, t_s: float, r: float, dt: float) -> Command:
        """PI toward the target; the stop condition turns the motor off (thesis 6.4)."""
        p = self.p
        # on the braking curve, entered and left at rest: a runner crossing the band backwards
        # (a 5 mH winding's current still braking it) went on 0.2 mm after the motor was cut.
        # (Moving in between does not restart the hold: the speed estimate's ADC-count noise.)
        # ... and moving away from the target hardly at all: cut while it creeps away (the 5 mH
        # set's current lagging the end game), it coasted on. (Not for the PID: the speed
        # estimate's ADC-count noise at the band's edge then spread its shift times over 7 ms.)
        toward_m_s = math.copysign(1.0, self.target_m - r) * self._speed_m_s
        still = (self._law != "braking_curve" or self.state != State.SHIFTING
                 or -p.braking_curve.stop_max_speed_away_m_s <= toward_m_s <= p.braking_curve.stop_max_speed_m_s)
        # in the band at tolerance_m; out of it again only beyond tolerance_m + exit_margin_m: a
        # runner resting near the edge must not restart the hold on every ADC count of noise. One
        # that moves on out of the band is not resting: on the curve, the 5 mH set's lagging current
        # carried it through the band and on 50-67 um, where the hold completed (parkact sweep)
        band_m = p.stop_tolerance_m + (p.stop_exit_margin_m if self._in_band_since is not None and still else 0.0)
        if abs(r - self.target_m) <= band_m and (still or self._in_band_since is not None):
            # the hold ends only with the reading no further back the way it came than creep_m
            # from where it was in the last creep_window_s: one moving back is a runner rebounding
            # (off P's block, below the speed estimate's ADC-count noise), and cut then it coasted
            # on out of the final-error spec (parkact sweep: the 5.2 mH set rested 56-60 um out of
            # P). (An overshoot on the far side does not count; nor a rebound already coming back.)
            back_m = self._approach_sign * (r - self.target_m)
            if self._in_band_since is None:
                self._in_band_since = t_s
                self._recent.clear()
            self._recent.append((t_s, back_m))
            while self._recent[0][0] < t_s - p.stop_creep_window_s - 1e-9:
                self._recent.popleft()
            creeping = back_m - min(b for _, b in self._recent) > p.stop_creep_m
            if t_s - self._in_band_since >= p.stop_hold_s and still and not creeping:
                if self.state == State.SHIFTING:
                    self._event(t_s, f"reached {self.target_gear.name}")
                self.state = State.READY
                self._correcting = False
                self._profile = None
                self.message = f"ready in {self.target_gear.name}"
                self.pid.reset()
                return OFF
        else:
            self._in_band_since = None
        if self.state == State.SHIFTING and self._law == "braking_curve":
            a = self.armature
            limit_v = self.pid.output_limit
            u = self.braking.voltage(self.target_m - r, self._speed_m_s, limit_v, a.resistance_ohm, a.inductance_h,
                                     p.current_limit_a, a.back_emf_v_s_per_m, self._current_a)
            return Command(self._limit_current(max(-limit_v, min(limit_v, u)), dt), True)
        setpoint = (self._profile.advance(dt, r, p.profile_max_lag_m) if self._profile is not None
                    else self.target_m)
        u = self._limit_current(self.pid.update(setpoint, r, dt), dt)
        return Command(u, True)

    def _toward_latch(self, r: float, dt: float) -> Command:
        """The PI toward the latch, and full voltage while the runner is slower than
        ``spring_full_drive_below_m_s``: the spring's force grows to the end of the stroke, and a
        runner stalled against it short of the latch needs all the motor has, not the PI's few
        volts for the last tenths of a millimetre (its integral takes seconds)."""
        u = self.pid.update(self.target_m, r, dt)
        if abs(self._speed_m_s) < self.p.spring_full_drive_below_m_s:
            u = math.copysign(self.pid.output_limit, self.target_m - r)
        return Command(self._limit_current(u, dt), True)

    def _spring_loading(self, t_s: float, r: float, dt: float) -> Command:
        p = self.p
        if t_s - self._phase_start > p.spring_timeout_s:
            self.trip(FaultBit.SPRING_LOAD_TIMEOUT, f"spring not latched within {p.spring_timeout_s:.2f} s", t_s)
            return OFF
        if self._confirm_since is None:
            if r <= self.target_m + p.latch_tolerance_m:
                # at the latch: motor off, and the position must stay (the latch holds)
                self._confirm_since = t_s
                self._confirm_ref = r
                return OFF
            return self._toward_latch(r, dt)
        if r - self._confirm_ref > p.release_rise_m:
            self._confirm_since = None
            self._attempt += 1
            self._event(t_s, f"latch did not hold (attempt {self._attempt - 1})")
            if self._attempt > p.max_attempts:
                self.trip(FaultBit.SPRING_LOAD_TIMEOUT, f"latch did not hold after {p.max_attempts} attempts", t_s)
                return OFF
            self.pid.reset()
            return self._toward_latch(r, dt)
        if t_s - self._confirm_since >= p.latch_confirm_s:
            self.spring_loaded = True
            self.state = State.READY
            self.target_gear = Gear.P
            self.target_m = p.p_m
            self.message = "ready in P (spring loaded)"
            self._event(t_s, "spring loaded and latched")
            self._update_gear(r)
        return OFF

    # ------------------------------------------------------------------ status
    @property
    def status(self) -> Status:
        return Status(state=self.state, gear=self.gear, target_gear=self.target_gear,
                      spring_loaded=self.spring_loaded, faults=self.supervisor.faults,
                      message=self.message, position_m=self.position_m, target_position_m=self.target_m,
                      voltage_v=self.command.voltage_v if self.command.enable else 0.0,
                      state_since_s=self.state_since_s)
