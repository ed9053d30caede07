"""The simulated park actuator: advance by a control period, read the sensors and the truth.

This is the plant's public API, free of ROS: the plant node (and a test, a tuner, a
benchmark) drives it with :meth:`Plant.step`. A bridge to the real rig would offer the same
``step``-shaped interface.

Example
-------
>>> plant = Plant(load_plant_params())
>>> out = plant.step(1e-3, voltage_v=-12.0)        # one 1 ms period at -12 V
>>> out.position_m, out.current_a, out.truth.cable_position_m
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from . import kernel as K
from .discretize import held_rotor, motor_matrices, zoh
from .params import PlantParams
from .sensors import CurrentSensor, PositionSensor, SupplySensor
from .thermal import REFERENCE_C, WindingThermal, friction_factor, resistance_at, torque_constant_at

#: the winding's R may move this fraction from the one the motor's matrices were made for before
#: they are made again (a numerical tolerance: a shift warms the winding about a kelvin, 0.4 % of R)
R_REDISCRETISE_FRAC = 1e-3


class Fault(enum.IntEnum):
    """Faults the simulated plant can be given (the values of ``InjectFault``)."""

    POWER_LOSS = 1
    POWER_RESTORE = 2
    POSITION_SENSOR_OPEN = 3
    POSITION_SENSOR_STUCK = 4
    CURRENT_SENSOR_OPEN = 5
    CABLE_BLOCKED = 6
    CLEAR = 7
    # the operating range's faults (levels in config/plant.yaml fault_levels)
    UNDERVOLTAGE = 8             # supply down to undervoltage_v, below the bridge's shutdown
    CRANKING_DIP = 9             # supply to crank_dip_v for crank_dip_s, then back
    OVERVOLTAGE = 10             # supply up to overvoltage_v
    MOTOR_OPEN = 11              # the armature circuit open (a broken brush or lead)
    BRIDGE_LEG_SHORT = 12        # one half-bridge's low side shorted: the armature only brakes
    CURRENT_SENSOR_OFFSET = 13   # the current sensor's zero off by current_offset_a
    POSITION_SENSOR_OFFSET = 14  # the pot's reading off by position_offset_m (slipped mounting)
    POSITION_SENSOR_NOISE = 15   # a noise burst of position_noise_m for position_noise_s
    POSITION_SENSOR_DRIFT = 16   # the pot's reading drifting at position_drift_m_per_s


@dataclass(frozen=True)
class PlantTruth:
    """Ground truth at the end of a step (SI units)."""

    time_s: float
    cable_position_m: float
    cable_speed_m_s: float
    drive_runner_position_m: float
    motor_angle_rad: float
    motor_speed_rad_s: float
    motor_current_a: float
    peak_current_a: float
    motor_voltage_v: float          # mean terminal voltage over the step
    supply_voltage_v: float
    spring_force_n: float
    gearbox_force_n: float
    latched: bool
    magnet_powered: bool
    bridge_enabled: bool
    spring_compression_m: float
    faults: int                     # bit (1 << Fault) per active fault


@dataclass(frozen=True)
class StepResult:
    position_m: float               # potentiometer reading of the drive runner
    current_a: float                # current-sensor reading
    truth: PlantTruth
    supply_v: float = float("nan")  # supply-rail reading


@dataclass(frozen=True)
class EnergyLedger:
    """Energy flows since the start, J (the model's books; see the energy-balance test)."""

    electrical_in_j: float
    copper_j: float
    mechanical_loss_j: float
    load_work_j: float
    stored_j: float


def command_error(voltage_v, enable, supply_voltage_v: float, tolerance_frac: float = 0.0) -> str | None:
    """Why a motor command cannot be carried out, or None when it can.

    The contract asks for a mean armature voltage within +-supply (``MotorCommand``); a
    bridge given anything else (NaN, +-inf, beyond ``supply_voltage_v``: the caller's
    bound, the supply now or the nominal one, whichever is higher, and ``tolerance_frac`` of
    it) must not guess: the caller turns the bridge off and says why.
    """
    if isinstance(voltage_v, bool) or not isinstance(voltage_v, (int, float, np.floating)):
        return f"motor command voltage {voltage_v!r} is not a number"
    if not math.isfinite(voltage_v):
        return f"motor command {voltage_v!r} V is not finite"
    if abs(voltage_v) > supply_voltage_v * (1.0 + tolerance_frac + 1e-9):
        return f"motor command {voltage_v:.6g} V beyond the +-{supply_voltage_v:g} V supply"
    if not isinstance(enable, (bool, np.bool_)):
        return f"motor command enable {enable!r} is not a bool"
    return None


def check_supply(voltage_v, ramp_s=0.0) -> None:
    """A supply setting: ``voltage_v`` (V) and ``ramp_s`` (s) each a finite number >= 0, else
    ValueError naming which."""
    for name, value in (("supply voltage_v", voltage_v), ("ramp_s", ramp_s)):
        if not (isinstance(value, (int, float, np.floating)) and not isinstance(value, bool)
                and math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


class Plant:
    """The park actuator of ``../shared/spec/model.md``, advanced in control periods.

    Parameters
    ----------
    params : PlantParams
        From :func:`parkact_plant.params.load_plant_params`.
    pwm_mode : {"averaged", "switching"}, optional
        Overrides ``bridge.mode``: the mean voltage, or the real sign-magnitude square wave.
    """

    def __init__(self, params: PlantParams, pwm_mode: str | None = None):
        self.params = params
        self.pwm_mode = pwm_mode or params.bridge.mode
        if self.pwm_mode not in ("averaged", "switching"):
            raise ValueError(f"pwm_mode must be 'averaged' or 'switching', got {self.pwm_mode!r}")
        p = params
        tr = p.transmission.ratio_m_per_rad
        m_r = p.runners.drive_runner_mass_kg
        m_c = p.runners.cable_runner_mass_kg
        self._j_coupled = p.motor.inertia_kg_m2 + (m_r + m_c) * tr ** 2
        self._j_split = p.motor.inertia_kg_m2 + m_r * tr ** 2
        kc = np.zeros(K.N_CONST)
        th = p.thermal
        cold = friction_factor(th, th.ambient_c)
        kc[K.K_R] = resistance_at(p.motor.resistance_ohm, th.ambient_c, th.copper_alpha_per_k)
        kc[K.K_L] = p.motor.inductance_h
        kc[K.K_KT] = torque_constant_at(p.motor.torque_constant_nm_per_a, th.ambient_c, th.magnet_kt_coeff_per_k)
        kc[K.K_J_COUPLED] = self._j_coupled
        kc[K.K_J_SPLIT] = self._j_split
        kc[K.K_BETA] = p.motor.viscous_nm_s_per_rad
        kc[K.K_I0] = p.motor.no_load_current_a
        kc[K.K_TR] = tr
        kc[K.K_ETA] = p.transmission.efficiency
        kc[K.K_R_MIN] = p.transmission.drive_runner_min_m
        kc[K.K_R_MAX] = p.transmission.drive_runner_max_m
        kc[K.K_M_CABLE] = m_c
        kc[K.K_T_STATIC] = p.runners.friction_static_nm * cold
        kc[K.K_T_DYNAMIC] = p.runners.friction_dynamic_nm * cold
        kc[K.K_F_C_STATIC] = p.runners.cable_friction_static_n * cold
        kc[K.K_F_C_DYNAMIC] = p.runners.cable_friction_dynamic_n * cold
        kc[K.K_W_STOP] = p.runners.stopped_speed_rad_s
        kc[K.K_VC_STOP] = p.runners.cable_stopped_speed_m_s
        kc[K.K_K_SPRING] = p.spring.stiffness_n_per_m
        kc[K.K_X0] = p.spring.preload_m
        kc[K.K_S_LOAD] = p.spring.loading_stroke_m
        kc[K.K_RELEASE_DELAY] = p.latch.release_delay_s
        kc[K.K_CAPTURE_GAP] = p.latch.capture_gap_m
        kc[K.K_F_PWM] = p.bridge.pwm_frequency_hz
        kc[K.K_V_DIODE] = p.bridge.diode_drop_v
        kc[K.K_V_UNDER] = p.bridge.undervoltage_v
        kc[K.K_V_RAIL] = p.bridge.supply_voltage_v
        self._kc = kc
        g = p.gearbox
        self._tables = (np.ascontiguousarray(g.increasing_position_m, dtype=float),
                        np.ascontiguousarray(g.increasing_force_n, dtype=float),
                        np.ascontiguousarray(g.decreasing_position_m, dtype=float),
                        np.ascontiguousarray(g.decreasing_force_n, dtype=float))
        if self.pwm_mode == "switching":
            self.substep_s = 1.0 / (p.bridge.pwm_frequency_hz * p.bridge.switching_substeps_per_period)
        else:
            self.substep_s = p.bridge.averaged_substep_s
        self._disc: dict[float, tuple] = {}
        self.winding = WindingThermal(th)
        self._r_discretised = kc[K.K_R]

        self._rng = np.random.default_rng(p.seed)
        self.position_sensor = PositionSensor(p.position_sensor, self._rng)
        self.current_sensor = CurrentSensor(p.current_sensor, self._rng)
        # a noise source of its own: adding this sensor left the other two's draws as they were
        self.supply_sensor = SupplySensor(p.supply_sensor, np.random.default_rng([p.seed, 1]))
        self._u = np.zeros(K.N_INPUT)
        self._u[K.U_SWITCHING] = 1.0 if self.pwm_mode == "switching" else 0.0
        self._faults = 0
        self.supply_voltage_v = p.bridge.supply_voltage_v
        self.magnet_powered = True
        #: the MCU's switch in the magnet's supply open (``MotorCommand.release_latch``)
        self.latch_release = False
        self.cable_blocked = False
        self.motor_open = False
        self.leg_shorted = False
        #: plant-time actions a fault scheduled (the crank's recovery, a burst's end): (t_s, what)
        self._timed: list[tuple[float, str]] = []
        self._ramp: tuple[float, float, float, float] | None = None     # (t0, v0, t1, v1) of a supply ramp
        self.enabled = False
        self.state = K.new_state()
        c0 = p.initial_cable_position_m
        self.state[K.S_C] = c0
        if p.initial_spring_loaded:
            self.state[K.S_MODE] = K.LATCHED
            self.state[K.S_R] = c0
        else:
            self.state[K.S_MODE] = K.SEPARATE     # spring relaxed, drive runner on its seat
            self.state[K.S_R] = c0 + p.spring.loading_stroke_m
        self.state[K.S_F_SP] = (p.spring.force_n(p.spring.loading_stroke_m)
                                if p.initial_spring_loaded else 0.0)
        self.set_supply(p.initial_supply_v)

    # ------------------------------------------------------------------ discretisation
    def _discretisation(self, dt_s: float):
        key = round(dt_s, 15)
        d = self._disc.get(key)
        if d is None:
            m, tr = self.params.motor, self.params.transmission.ratio_m_per_rad
            r_ohm, kt = self._kc[K.K_R], self._kc[K.K_KT]
            mats = []
            for j in (self._j_coupled, self._j_split):
                a, b = motor_matrices(r_ohm, m.inductance_h, kt, j, m.viscous_nm_s_per_rad, tr)
                mats.extend(zoh(a, b, dt_s))
            d = (*mats, *held_rotor(r_ohm, m.inductance_h, dt_s))
            self._disc[key] = d
        return d

    # ------------------------------------------------------------------ stepping
    def step(self, dt_s: float, voltage_v: float, enable: bool = True, release_latch: bool = False) -> StepResult:
        """Advance by ``dt_s`` with ``voltage_v`` asked of the bridge (held), then read the sensors.

        ``release_latch`` opens the magnet's supply for the period: the latch lets go
        ``latch.release_delay_s`` after its magnet went unpowered, as after a power loss.

        Raises
        ------
        ValueError
            ``voltage_v`` or ``dt_s`` not finite, or ``dt_s`` not positive. The plant is unchanged.
        """
        if not (isinstance(voltage_v, (int, float, np.floating)) and math.isfinite(voltage_v)):
            raise ValueError(f"voltage_v must be a finite number of volts, got {voltage_v!r}")
        if not (isinstance(dt_s, (int, float, np.floating)) and math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be a positive finite time in seconds, got {dt_s!r}")
        n_sub = max(1, int(round(dt_s / self.substep_s)))
        sub = dt_s / n_sub
        ad_c, bd_c, ad_s, bd_s, sa, sb = self._discretisation(sub)
        u = self._u
        if self._timed:
            self._run_timed()
        if self._ramp is not None:
            self._follow_ramp()
        u[K.U_V_CMD] = 0.0 if self.leg_shorted else float(voltage_v)
        # an open armature takes no current whatever the bridge does; a shorted leg brakes it always
        u[K.U_ENABLE] = 0.0 if self.motor_open else 1.0 if (enable or self.leg_shorted) else 0.0
        u[K.U_SUPPLY] = self.supply_voltage_v
        self.latch_release = bool(release_latch)
        u[K.U_MAGNET] = 1.0 if self.magnet_on else 0.0
        u[K.U_BLOCKED] = 1.0 if self.cable_blocked else 0.0
        self.enabled = bool(enable)
        copper_before_j = self.state[K.S_E_CU]
        K.advance(self.state, self._kc, u, self._tables, ad_c, bd_c, ad_s, bd_s, sa, sb, sub, n_sub)
        self._warm(self.state[K.S_E_CU] - copper_before_j, dt_s)
        if self.position_sensor.fault_drift_m_per_s:
            self.position_sensor.fault_offset_m += self.position_sensor.fault_drift_m_per_s * dt_s
        return self.read()

    def _warm(self, copper_j: float, dt_s: float) -> None:
        """The winding heats by the period's copper losses; R follows it (re-discretised once it
        moved 0.1 %: a shift warms the winding by about a kelvin, 0.4 % of R)."""
        th = self.params.thermal
        t_c = self.winding.heat(float(copper_j), dt_s)
        r_ohm = resistance_at(self.params.motor.resistance_ohm, t_c, th.copper_alpha_per_k)
        if abs(r_ohm - self._r_discretised) > R_REDISCRETISE_FRAC * self._r_discretised:
            self._kc[K.K_R] = self._r_discretised = r_ohm     # the kernel and its matrices agree
            self._disc.clear()

    def run_schedule(self, period_s: float, volts) -> np.ndarray:
        """Open loop: one voltage per period (bridge enabled), all in one compiled call.

        Returns an array of rows ``(t, cable, drive runner, current, speed)`` per period.
        """
        volts = np.ascontiguousarray(volts, dtype=float)
        if not np.all(np.isfinite(volts)):
            raise ValueError("volts must be finite")
        n_sub = max(1, int(round(period_s / self.substep_s)))
        sub = period_s / n_sub
        u = self._u
        u[K.U_ENABLE] = 1.0
        u[K.U_SUPPLY] = self.supply_voltage_v
        u[K.U_MAGNET] = 1.0 if self.magnet_on else 0.0
        u[K.U_BLOCKED] = 1.0 if self.cable_blocked else 0.0
        self.enabled = True
        out = np.zeros((len(volts), 5))
        K.simulate(self.state, self._kc, u, self._tables, *self._discretisation(sub), sub, n_sub, volts, out)
        return out

    def replay(self, period_s: float, inputs: np.ndarray) -> np.ndarray:
        """Open loop through recorded inputs, in compiled calls (see ``kernel.replay``), the
        winding heating as it does in :meth:`step`: from the same inputs, the same trajectory.

        ``inputs``: rows ``(voltage, enable, supply, realign_m, realign_rad_s, realign_a)`` per
        period (NaN: no realignment). Returns rows
        ``(drive runner m, current A)`` at the end of each period (the sensors' inputs, noise-free).
        """
        inputs = np.ascontiguousarray(inputs, dtype=float)
        if inputs.ndim != 2 or inputs.shape[1] != 6 or not np.all(np.isfinite(inputs[:, :3])):
            raise ValueError("inputs must be rows (voltage, enable, supply, realign_m, realign_rad_s, realign_a) "
                             "with finite voltages")
        n_sub = max(1, int(round(period_s / self.substep_s)))
        sub = period_s / n_sub
        out = np.zeros((len(inputs), 2))
        th = self.params.thermal
        winding = np.zeros(K.N_WINDING)
        winding[[K.W_T, K.W_AMBIENT, K.W_R_TH, K.W_TAU, K.W_R20, K.W_ALPHA, K.W_REF, K.W_R_DISC, K.W_R_FRAC]] = (
            self.winding.temperature_c, th.ambient_c, th.winding_resistance_k_per_w, th.winding_time_constant_s,
            self.params.motor.resistance_ohm, th.copper_alpha_per_k, REFERENCE_C, self._r_discretised,
            R_REDISCRETISE_FRAC)
        k = 0
        while k < len(inputs):
            # the kernel hands back when the winding's R moved: new matrices, then on
            k = K.replay(self.state, self._kc, self._u, self._tables, *self._discretisation(sub), sub, n_sub,
                         inputs, out, k, winding)
            if self._kc[K.K_R] != self._r_discretised:
                self._r_discretised = self._kc[K.K_R]
                self._disc.clear()
        self.winding.temperature_c = float(winding[K.W_T])
        return out

    def read(self) -> StepResult:
        """Sample both sensors now (no time passes)."""
        s = self.state
        return StepResult(position_m=self.position_sensor.read(s[K.S_R]),
                          current_a=self.current_sensor.read(s[K.S_I]),
                          truth=self.truth, supply_v=self.supply_sensor.read(self.supply_voltage_v))

    @property
    def magnet_on(self) -> bool:
        """The holding magnet has power: the supply above its drop-out, its switch not opened."""
        return self.magnet_powered and not self.latch_release

    @property
    def truth(self) -> PlantTruth:
        s = self.state
        s_load = self.params.spring.loading_stroke_m
        mode = int(s[K.S_MODE])
        if mode == K.LATCHED:
            delta = s_load
        elif mode == K.SPLIT:
            delta = min(max(s_load - (s[K.S_R] - s[K.S_C]), 0.0), s_load)
        else:
            delta = 0.0
        return PlantTruth(
            time_s=float(s[K.S_T]), cable_position_m=float(s[K.S_C]), cable_speed_m_s=float(s[K.S_VC]),
            drive_runner_position_m=float(s[K.S_R]),
            motor_angle_rad=float(s[K.S_R] / self.params.transmission.ratio_m_per_rad),
            motor_speed_rad_s=float(s[K.S_W]), motor_current_a=float(s[K.S_I]),
            peak_current_a=float(s[K.S_I_PEAK]), motor_voltage_v=float(s[K.S_V_MEAN]),
            supply_voltage_v=self.supply_voltage_v, spring_force_n=float(s[K.S_F_SP]),
            gearbox_force_n=float(s[K.S_F_GB]), latched=mode == K.LATCHED,
            magnet_powered=self.magnet_on,
            bridge_enabled=self.enabled and self.supply_voltage_v >= self.params.bridge.undervoltage_v,
            spring_compression_m=float(delta), faults=self._faults)

    @property
    def armature(self) -> tuple[float, float]:
        """The armature as it is now: resistance (ohm, at the winding's temperature) and torque
        constant (N m/A, equal to the back-emf constant in V s/rad; at the ambient)."""
        return float(self._kc[K.K_R]), float(self._kc[K.K_KT])

    @property
    def latch_current_a(self) -> float:
        """The armature current that holds the drive runner at the latch against the fully
        compressed spring (A): the spring loading's last and largest need,

        ``i = (k (x0 + s_load) tr / eta + T_f) / kt + i0``

        with the spring rate ``k`` and preload ``x0`` (thesis 5.2), the loading stroke ``s_load``,
        the transmission ratio ``tr`` (m/rad) and efficiency ``eta`` (the motor compresses the
        spring: model.md section 3), the runners' dynamic friction at the motor ``T_f`` (at the
        ambient's grease), the torque constant ``kt`` and the no-load current ``i0`` now. A motor
        whose stall current ``V/R`` is below it cannot load the spring at that supply."""
        kc = self._kc
        force_n = kc[K.K_K_SPRING] * (kc[K.K_X0] + kc[K.K_S_LOAD])
        torque_nm = force_n * kc[K.K_TR] / kc[K.K_ETA] + kc[K.K_T_DYNAMIC]
        return float(torque_nm / kc[K.K_KT] + kc[K.K_I0])

    @property
    def energy(self) -> EnergyLedger:
        s = self.state
        return EnergyLedger(electrical_in_j=float(s[K.S_E_IN]), copper_j=float(s[K.S_E_CU]),
                            mechanical_loss_j=float(s[K.S_E_LOSS]), load_work_j=float(s[K.S_E_LOAD]),
                            stored_j=float(K.stored_energy(s, self._kc)))

    def _run_timed(self) -> None:
        now = float(self.state[K.S_T])
        due = [w for t, w in self._timed if t <= now + 1e-12]
        self._timed = [(t, w) for t, w in self._timed if t > now + 1e-12]
        for what in due:
            if what.startswith("supply "):
                self.set_supply(float(what.split()[1]))
            elif what == "noise_end":
                self.position_sensor.fault_noise_m = 0.0

    def _follow_ramp(self) -> None:
        t0, v0, t1, v1 = self._ramp
        now = float(self.state[K.S_T])
        frac = min(1.0, max(0.0, (now - t0) / (t1 - t0)))
        self.set_supply(v0 + frac * (v1 - v0), keep_ramp=True)
        if frac >= 1.0:
            self._ramp = None

    def ramp_supply(self, voltage_v: float, ramp_s: float) -> str:
        """The supply to ``voltage_v`` linearly over ``ramp_s`` of plant time from now (a slow sag,
        a charging system coming up); ``ramp_s`` 0 is :meth:`set_supply`. ValueError for a
        voltage that is not finite and >= 0 or a ramp that is not finite and >= 0."""
        check_supply(voltage_v, ramp_s)
        if ramp_s == 0.0:
            return self.set_supply(voltage_v)
        now = float(self.state[K.S_T])
        self._ramp = (now, self.supply_voltage_v, now + float(ramp_s), float(voltage_v))
        return f"supply {self.supply_voltage_v:.2f} V -> {voltage_v:.2f} V over {ramp_s:g} s"

    # ------------------------------------------------------------------ supply
    def set_supply(self, voltage_v: float, keep_ramp: bool = False) -> str:
        """The vehicle's supply at the actuator from now on (V; a plant input: a cranking dip, a
        sag, an over-voltage). The bridge makes its mean voltage from it (below its
        undervoltage it shuts off), the freewheel diodes clamp to it, the magnet holds while it
        stays above ``latch.magnet_dropout_v``. Raises ValueError unless finite and >= 0."""
        check_supply(voltage_v)
        if not keep_ramp:
            self._ramp = None
        self.supply_voltage_v = float(voltage_v)
        self.magnet_powered = self.supply_voltage_v >= self.params.latch.magnet_dropout_v
        if voltage_v > 0.0:           # lost: the bulk capacitor holds the last rail
            self._kc[K.K_V_RAIL] = self.supply_voltage_v
        return f"supply {self.supply_voltage_v:.2f} V"

    # ------------------------------------------------------------------ faults
    def inject(self, fault: int) -> str:
        """Apply a :class:`Fault`; returns what was done. Raises ValueError for an unknown code."""
        try:
            f = Fault(int(fault))
        except ValueError:
            raise ValueError(f"unknown fault code {fault!r}; known: "
                             + ", ".join(f"{x.value}={x.name}" for x in Fault)) from None
        if f == Fault.POWER_LOSS:
            self.set_supply(0.0)
        elif f in (Fault.POWER_RESTORE, Fault.CLEAR):
            self.set_supply(self.params.bridge.supply_voltage_v)
        lv = self.params.fault_levels
        now = float(self.state[K.S_T])
        if f == Fault.UNDERVOLTAGE:
            self.set_supply(lv.undervoltage_v)
        elif f == Fault.CRANKING_DIP:
            self._timed.append((now + lv.crank_dip_s, f"supply {self.supply_voltage_v!r}"))   # back to what it was
            self.set_supply(lv.crank_dip_v)
        elif f == Fault.OVERVOLTAGE:
            self.set_supply(lv.overvoltage_v)
        elif f == Fault.MOTOR_OPEN:
            self.motor_open = True
        elif f == Fault.BRIDGE_LEG_SHORT:
            self.leg_shorted = True
        elif f == Fault.CURRENT_SENSOR_OFFSET:
            self.current_sensor.fault_offset_a = lv.current_offset_a
        elif f == Fault.POSITION_SENSOR_OFFSET:
            self.position_sensor.fault_offset_m = lv.position_offset_m
        elif f == Fault.POSITION_SENSOR_DRIFT:
            self.position_sensor.fault_drift_m_per_s = lv.position_drift_m_per_s
        elif f == Fault.POSITION_SENSOR_NOISE:
            self.position_sensor.fault_noise_m = lv.position_noise_m
            self._timed.append((now + lv.position_noise_s, "noise_end"))
        if f == Fault.POSITION_SENSOR_OPEN:
            self.position_sensor.open = True
        elif f == Fault.POSITION_SENSOR_STUCK:
            self.position_sensor.stuck = True
        elif f == Fault.CURRENT_SENSOR_OPEN:
            self.current_sensor.open = True
        elif f == Fault.CABLE_BLOCKED:
            self.cable_blocked = True
        if f == Fault.CLEAR:
            self.position_sensor.open = self.position_sensor.stuck = False
            self.current_sensor.open = False
            self.cable_blocked = False
            self.motor_open = self.leg_shorted = False
            self.current_sensor.fault_offset_a = 0.0
            self.position_sensor.fault_offset_m = self.position_sensor.fault_noise_m = 0.0
            self.position_sensor.fault_drift_m_per_s = 0.0
            self._timed = []
            self._faults = 0
        elif f == Fault.POWER_RESTORE:
            self._faults &= ~(1 << Fault.POWER_LOSS)
        else:
            self._faults |= 1 << f
        return f"{f.name.lower()} applied at t={self.state[K.S_T]:.4f} s"
