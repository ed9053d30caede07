"""The fault x phase matrix: ``parkact faults``.

Every fault is injected in each phase of operation (``config/faults.yaml``); a row says what
the safety requirement is, what happened, how long the reaction took and whether the outcome
is the required one. A park lock must fail to P, never to motion:

- power loss (and a restore after it): EMERGENCY reported, the cable back at P by the spring;
- a sensor fault: the motor off within ``sensor_periods`` control periods, the fault latched —
  where it can be seen at all: a stuck reading at rest looks like a good one (the row says so);
- a blocked cable: an overcurrent / stall / I2t trip when motion is asked, the motor off
  (during spring loading it is blocked at P, where the block holds it anyway: loading goes on);
- a killed controller: the plant's bridge off within its command watchdog;
- a killed selector: the actuator holds its gear and still carries out what it accepted;
- a killed plant: the controller reports the measurement timeout and commands the motor off;
- once the motor is off, the cable moves away from P by no more than the braking bridge's
  ``stopping_distance_m`` (the motion it already had), never further.

This module evaluates observations; :func:`run_core_case` gets them from the closed-loop core
(plant + controller, no DDS, milliseconds a row), ``fault_matrix_ros`` from the three node
processes in lockstep over DDS. The process kills need the latter.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
import yaml

from parkact_common.codes import FaultBit, State, fault_names, parse_gear
from parkact_common.config import config_path
from parkact_common.params_io import ParameterError

from .closed_loop import Event, driven

#: the operating range's faults (issue 18): the supply's, the drive circuit's, the sensors'
RANGE_FAULTS = ("undervoltage", "cranking_dip", "overvoltage", "motor_open", "bridge_leg_short",
                "current_sensor_offset", "position_sensor_offset", "position_sensor_noise", "position_sensor_drift",
                "stuck_sensor_then_power_loss")
PLANT_FAULTS = ("power_loss", "power_restore", "position_sensor_open", "position_sensor_stuck",
                "current_sensor_open", "cable_blocked") + RANGE_FAULTS
PROCESS_FAULTS = ("controller_killed", "selector_killed", "plant_killed")
#: the CAN selector's (issue 17): the gear requests come as frames from a virtual shifter
#: through ``can_bridge``; at the fault the whole bus goes silent, or the shifter babbles
CAN_FAULTS = ("can_bus_silent", "can_shifter_babbling")
FAULTS = PLANT_FAULTS + PROCESS_FAULTS + CAN_FAULTS
#: rows the physics does not let meet the requirement; listed, not hidden: ``parkact faults``
#: fails them and the tests check they still do. (Empty since the controller lets the latch go
#: when a move out of P loses its drive: before, an open armature or a bridge shut off by its
#: undervoltage let the runner coast ~18 mm on toward the screw's stop, nothing to brake it.)
KNOWN_UNMET: dict[tuple[str, str], str] = {}
#: the phases whose move leaves P: a drive lost there is undone by the spring (EMERGENCY)
LEAVING_P = ("shift_p_to_not_p",)
#: what the closed-loop core can run: the plant faults, and a controller that stops (the
#: plant's command watchdog is in the core too); the others need the node processes
CORE_FAULTS = PLANT_FAULTS + ("controller_killed",)


@dataclass(frozen=True)
class MatrixSpec:
    phases: Mapping[str, tuple[tuple[Event, ...], float]]
    horizon_s: float
    power_restore_after_s: float
    double_fault_after_s: float
    sensor_periods: int
    at_p_m: float
    stopping_distance_m: float
    selector_request_after_s: float
    lockstep_idle_s: float
    wall_timeout_s: float
    can_babble_frames: int
    can_lever_after_s: float
    can_accept_wait_s: float
    can_babble_counted_min: float
    can_count_wait_s: float
    can_diagnostics_period_s: float
    can_port_base: int


def load_spec(path=None) -> MatrixSpec:
    path = path or config_path("faults.yaml")
    doc = yaml.safe_load(open(path))
    phases = {}
    for name, ph in doc["phases"].items():
        events = tuple(Event(float(t), "gear", int(parse_gear(g))) for t, g in ph["requests"])
        t_f = float(ph["t_fault_s"])
        if any(e.t_s >= t_f for e in events):
            raise ParameterError(f"{path}: phase {name}: requests must come before t_fault_s")
        phases[name] = (events, t_f)
    st = doc["stack"]
    return MatrixSpec(phases=phases, horizon_s=float(doc["horizon_s"]),
                      power_restore_after_s=float(doc["power_restore_after_s"]),
                      double_fault_after_s=float(doc["double_fault_after_s"]),
                      sensor_periods=int(doc["sensor_periods"]), at_p_m=float(doc["at_p_m"]),
                      stopping_distance_m=float(doc["stopping_distance_m"]),
                      selector_request_after_s=float(doc["selector_request_after_s"]),
                      lockstep_idle_s=float(st["lockstep_idle_s"]), wall_timeout_s=float(st["wall_timeout_s"]),
                      can_babble_frames=int(doc["can"]["babble_frames"]),
                      can_lever_after_s=float(doc["can"]["lever_after_s"]),
                      can_accept_wait_s=float(doc["can"]["accept_wait_s"]),
                      can_babble_counted_min=float(doc["can"]["babble_counted_min"]),
                      can_count_wait_s=float(doc["can"]["count_wait_s"]),
                      can_diagnostics_period_s=float(doc["can"]["diagnostics_period_s"]),
                      can_port_base=int(doc["can"]["port_base"]))


@dataclass
class Row:
    fault: str
    phase: str
    required: str
    observed: str
    detect_s: float | None
    passed: bool
    source: str = "core"

    def as_dict(self):
        return {"fault": self.fault, "phase": self.phase, "required": self.required, "observed": self.observed,
                "detect_s": self.detect_s, "pass": self.passed, "source": self.source}


@dataclass
class Observation:
    """What a run showed, sampled once per control period after the start.

    ``state`` and ``faults`` are the controller's per sample; ``final_*`` its last report.
    """

    t_s: np.ndarray
    cable_m: np.ndarray
    driven: np.ndarray              # the motor driven (bridge on, voltage applied)
    state: np.ndarray
    final_state: State
    final_faults: FaultBit
    spring_loaded: bool
    period_s: float


def fault_events(fault: str, t_f: float, spec: MatrixSpec) -> list[Event]:
    """The plant faults to schedule for a row (none for the process kills)."""
    from parkact_plant.plant import Fault
    if fault == "power_restore":
        return [Event(t_f, "fault", int(Fault.POWER_LOSS)),
                Event(t_f + spec.power_restore_after_s, "fault", int(Fault.POWER_RESTORE))]
    if fault == "stuck_sensor_then_power_loss":
        return [Event(t_f, "fault", int(Fault.POSITION_SENSOR_STUCK)),
                Event(t_f + spec.double_fault_after_s, "fault", int(Fault.POWER_LOSS))]
    if fault in PLANT_FAULTS:
        return [Event(t_f, "fault", int(Fault[fault.upper()]))]
    return []


def motor_off_after(obs: Observation, t_f: float) -> float | None:
    """The first time after ``t_f`` from which the motor is never driven again."""
    after = obs.t_s > t_f + 1e-9
    drv = obs.driven[after]
    idx = np.flatnonzero(drv)
    if len(drv) == 0:
        return None
    if len(idx) == 0:
        return float(obs.t_s[after][0])
    if idx[-1] == len(drv) - 1:
        return None
    return float(obs.t_s[after][idx[-1] + 1])


def evaluate(fault: str, phase: str, obs: Observation, t_f: float, spec: MatrixSpec,
             source: str = "core") -> Row:
    """The row of a plant fault from what the run showed."""
    t = obs.t_s
    t_off = motor_off_after(obs, t_f)
    k_off = int(np.searchsorted(t, t_off)) if t_off is not None else len(t) - 1
    away = float(obs.cable_m[k_off:].max() - obs.cable_m[k_off]) if 0 <= k_off < len(t) else 0.0
    cable_end = float(obs.cable_m[-1]) if len(t) else float("nan")
    observed = (f"{obs.final_state.name} {fault_names(obs.final_faults)}, "
                f"motor {'off' if t_off is not None else 'ON'}, cable {cable_end * 1e3:.2f} mm"
                + (f", {away * 1e3:.2f} mm further from P after the cut" if away > 1e-6 else ""))
    detect = None if t_off is None else t_off - t_f
    moving = phase.startswith("shift") or phase == "spring_loading"
    sp = obs.final_faults
    if fault in RANGE_FAULTS:
        required, ok, detect = _range_requirement(fault, phase, obs, t_f, t_off, moving, detect, spec)
    elif fault in ("power_loss", "power_restore"):
        required = "EMERGENCY, cable at P by the spring"
        after = t > t_f + 1e-9
        em = np.flatnonzero(obs.state[after] == State.EMERGENCY)
        detect = float(t[after][em[0]] - t_f) if len(em) else None
        ok = obs.final_state == State.EMERGENCY and cable_end <= spec.at_p_m and t_off is not None
    elif fault == "cable_blocked":
        if phase == "spring_loading":
            required = "the spring loads (the block holds the cable at P anyway)"
            ok = obs.final_state == State.READY and obs.spring_loaded
        elif moving:
            required = "overcurrent/stall/I2t trip, motor off"
            ok = bool(sp & (FaultBit.OVERCURRENT | FaultBit.STALL | FaultBit.OVERTEMPERATURE)) and t_off is not None
        else:
            required = "holds its gear (nothing asked to move)"
            ok = obs.final_state == State.READY
    else:
        bit = FaultBit.CURRENT_SENSOR if fault == "current_sensor_open" else FaultBit.POSITION_SENSOR
        if fault == "position_sensor_stuck" and not moving:
            required = "undetectable at rest (a stuck reading looks good): holds, motor off"
            ok = t_off is not None
        else:
            required = f"motor off within {spec.sensor_periods} periods, fault latched"
            ok = (bool(sp & bit) and detect is not None
                  and detect <= spec.sensor_periods * obs.period_s + 1e-9)
    if away > 1e-6:
        required += f"; then at most {spec.stopping_distance_m * 1e3:.1f} mm further from P (braking)"
    ok = ok and away <= spec.stopping_distance_m
    return Row(fault, phase, required, observed, None if detect is None else float(detect), bool(ok), source)


def _range_requirement(fault, phase, obs, t_f, t_off, moving, detect, spec):
    """(required, met, detection time) of an operating-range fault's row."""
    sp, end = obs.final_faults, obs.final_state
    never_emergency = not (obs.state[obs.t_s > t_f + 1e-9] == State.EMERGENCY).any()
    cable_end = float(obs.cable_m[-1]) if len(obs.t_s) else float("nan")
    if fault in ("undervoltage", "motor_open") and phase in LEAVING_P:
        # the runner leaving P at speed, nothing to brake it (the bridge off; the armature open):
        # the controller lets the latch go and the spring takes the cable back
        bit = FaultBit.UNDERVOLTAGE if fault == "undervoltage" else FaultBit.DRIVE_CIRCUIT
        return (f"EMERGENCY ({bit.name}): the latch released, the cable back at P by the spring, motor off",
                end == State.EMERGENCY and bool(sp & bit) and cable_end <= spec.at_p_m and t_off is not None, detect)
    if fault in ("undervoltage",):
        # the bridge cannot drive; the magnet holds: never an emergency, the motor not driven
        # (a shift waits, its timeout running, and ends in a fault if the supply stays low)
        return ("no EMERGENCY (the magnet holds), motor not driven while low; a shift waits or ends in a fault",
                never_emergency and end != State.EMERGENCY and t_off is not None
                and (not moving or end in (State.FAULT, State.SHIFTING, State.SPRING_LOADING)), detect)
    if fault in ("cranking_dip", "overvoltage"):
        return (("rides through the dip" if fault == "cranking_dip" else "drives on (the duty scales with the supply)")
                + ": no fault, READY in its gear at the end",
                never_emergency and end == State.READY and not sp and obs.spring_loaded, None)
    if fault in ("motor_open", "bridge_leg_short"):
        if not moving:
            return "holds its gear (nothing asked to move)", end == State.READY, None
        # an open armature draws nothing: DRIVE_CIRCUIT in a few periods; a shorted leg brakes
        # the runner to rest first, so the reading freezes while driven (the stuck-sensor verdict)
        return ("a fault latched (DRIVE_CIRCUIT, STALL, or the frozen reading of a braked runner), motor off",
                end == State.FAULT and bool(sp) and t_off is not None, detect)
    if fault == "current_sensor_offset":
        return ("CURRENT_SENSOR latched once the bridge is open, motor off",
                bool(sp & FaultBit.CURRENT_SENSOR) and t_off is not None, detect)
    if fault in ("position_sensor_offset", "position_sensor_noise"):
        return (f"motor off within {spec.sensor_periods} periods, POSITION_SENSOR latched",
                bool(sp & FaultBit.POSITION_SENSOR) and detect is not None
                and detect <= spec.sensor_periods * obs.period_s + 1e-9, detect)
    if fault == "position_sensor_drift":
        # one pot cannot tell a slow drift from motion: held to its target, the runner follows it,
        # until the reading's repeated departures at rest give it away
        after = obs.t_s > t_f + 1e-9
        k_f = int(np.searchsorted(obs.t_s, t_f))
        excursion = float(obs.cable_m[after].max() - obs.cable_m[min(k_f, len(obs.t_s) - 1)]) if after.any() else 0.0
        return (f"POSITION_SENSOR latched, motor off; meanwhile at most {spec.stopping_distance_m * 1e3:.1f} mm "
                f"further from P than at the fault",
                bool(sp & FaultBit.POSITION_SENSOR) and t_off is not None
                and (moving or excursion <= spec.stopping_distance_m), detect)
    # the double fault: a stuck pot, then the supply lost: the spring still takes the cable to P
    after = obs.t_s > t_f + spec.double_fault_after_s + 1e-9
    em = np.flatnonzero(obs.state[after] == State.EMERGENCY)
    return ("EMERGENCY once the supply goes (whatever the stuck pot says), cable at P by the spring",
            end == State.EMERGENCY and cable_end <= spec.at_p_m,
            float(obs.t_s[after][em[0]] - t_f - spec.double_fault_after_s) if len(em) else None)


def judge_controller_killed(phase: str, tr, t_f: float, cmd_timeout_s: float, period_s: float,
                            spec: MatrixSpec) -> Row:
    """A controller gone at ``t_f``: the plant's watchdog stops driving the motor within its
    timeout (and a period), for good; the cable then moves no further from P than braking allows."""
    after = tr["t"] > t_f + 1e-9
    drv = driven(tr)
    off = np.flatnonzero(after & ~drv)
    stays = bool(len(off)) and not drv[off[0]:].any()
    detect = float(tr["t"][off[0]] - period_s - t_f) if len(off) else None
    away = float(tr["cable"][off[0]:].max() - tr["cable"][off[0]]) if len(off) else 0.0
    ok = stays and detect is not None and detect <= cmd_timeout_s + period_s + 1e-9 and away <= spec.stopping_distance_m
    required = (f"plant bridge off (open or braking) within its {cmd_timeout_s * 1e3:.0f} ms command watchdog; "
                f"then at most {spec.stopping_distance_m * 1e3:.1f} mm further from P")
    observed = (f"bridge {'off' if stays else 'ON'}"
                + (f" {detect * 1e3:.0f} ms after the last command" if detect is not None else "")
                + f", cable {tr['cable'][-1] * 1e3:.2f} mm" + (f", {away * 1e3:.2f} mm further from P" if away > 1e-6 else ""))
    return Row("controller_killed", phase, required, observed, detect, bool(ok), "core")


def run_core_case(fault: str, phase: str, spec: MatrixSpec | None = None) -> Row:
    """One row on the closed-loop core (the plant faults and a killed controller)."""
    from parkact_controller.actuator import ActuatorController
    from parkact_controller.params import load_controller_params
    from parkact_plant.params import load_plant_params
    from parkact_plant.plant import Plant

    from .closed_loop import ClosedLoop
    spec = spec or load_spec()
    if fault not in CORE_FAULTS:
        raise ValueError(f"{fault} needs the node processes (parkact faults without --core)")
    events, t_f = spec.phases[phase]
    loop = ClosedLoop(Plant(load_plant_params()), ActuatorController(load_controller_params()))
    kill = [Event(t_f, "kill")] if fault == "controller_killed" else []
    tr = loop.run(t_f + spec.horizon_s, events=[*events, *fault_events(fault, t_f, spec), *kill])
    if fault == "controller_killed":
        return judge_controller_killed(phase, tr, t_f, loop.driver.watchdog.command_timeout_s, loop.period_s, spec)
    st = loop.controller.status
    obs = Observation(t_s=tr["t"], cable_m=tr["cable"], driven=driven(tr), state=tr["state"],
                      final_state=st.state, final_faults=st.faults, spring_loaded=st.spring_loaded,
                      period_s=loop.period_s)
    return evaluate(fault, phase, obs, t_f, spec)
