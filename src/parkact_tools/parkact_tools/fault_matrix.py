"""Fault x phase matrix on the closed-loop core (plant + controller, no DDS): ``parkact faults``.

Every plant fault is injected in each phase of operation; the row says what the safety
requirement is, what happened, how long the supervisor took (from the injection until the
motor stays off, or until the required state), and whether the outcome is the required one.
A park lock must fail to P, never to motion:

- power loss (and a restore after it): EMERGENCY reported, the cable back at P by the spring;
- a sensor fault: the motor off within ``sensor_periods`` control periods, the fault latched —
  where it can be seen at all: a stuck reading at rest looks like a good one (the row says so);
- a blocked cable: an overcurrent / stall / I2t trip when motion is asked, the motor off
  (during spring loading it is blocked at P, where the block holds it anyway: loading goes on);
- no fault moves the cable away from P by more than ``coast_m`` after the motor is off.

Process kills and a network partition need the real processes: they are not in this matrix.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from parkact_common.codes import FaultBit, State
from parkact_controller.actuator import ActuatorController
from parkact_controller.params import load_controller_params
from parkact_plant.params import load_plant_params
from parkact_plant.plant import Fault, Plant

from .closed_loop import ClosedLoop, Event

#: phase -> (events before the fault, fault time); times in s of the closed loop
PHASES = {
    "spring_loading": ((), 0.05),
    "ready_p": ((), 0.35),
    "shift_p_to_not_p": ((Event(0.4, "gear", 1),), 0.45),
    "ready_not_p": ((Event(0.4, "gear", 1),), 0.75),
    "shift_not_p_to_p": ((Event(0.4, "gear", 1), Event(0.8, "gear", 0)), 0.83),
}
FAULTS = ("power_loss", "power_restore", "position_sensor_open", "position_sensor_stuck",
          "current_sensor_open", "cable_blocked")


@dataclass
class Row:
    fault: str
    phase: str
    required: str
    observed: str
    detect_s: float | None
    passed: bool

    def as_dict(self):
        return {"fault": self.fault, "phase": self.phase, "required": self.required, "observed": self.observed,
                "detect_s": self.detect_s, "pass": self.passed}


def run_case(fault: str, phase: str, sensor_periods: int = 5, coast_m: float = 0.5e-3, horizon_s: float = 0.6) -> Row:
    events, t_f = PHASES[phase]
    loop = ClosedLoop(Plant(load_plant_params()), ActuatorController(load_controller_params()))
    inject = [Event(t_f, "fault", int(Fault.POWER_LOSS))]
    if fault == "power_restore":
        inject.append(Event(t_f + 0.1, "fault", int(Fault.POWER_RESTORE)))
    elif fault != "power_loss":
        inject = [Event(t_f, "fault", int(Fault[fault.upper()]))]
    tr = loop.run(t_f + horizon_s, events=[*events, *inject])
    t, after = tr["t"], tr["t"] > t_f + 1e-9
    enable = tr["enable"][after]
    stays_off = next((k for k in range(len(enable)) if not enable[k:].any()), None)
    t_off = t[after][stays_off] if stays_off is not None else None
    st = loop.controller.status
    period = loop.period_s
    cable_end = loop.plant.truth.cable_position_m
    # motion away from P once the motor is off (coasting included)
    ref_k = np.searchsorted(t, t_off) if t_off is not None else len(t) - 1
    away = float(tr["cable"][ref_k:].max() - tr["cable"][ref_k]) if ref_k < len(t) else 0.0
    observed = (f"{st.state.name} {'|'.join(f.name for f in FaultBit if f and st.faults & f) or 'no fault'}, "
                f"motor {'off' if t_off is not None else 'ON'}, cable {cable_end * 1e3:.2f} mm"
                + (f", {away * 1e3:.2f} mm further from P after the cut" if away > 1e-6 else ""))
    detect = None if t_off is None else float(t_off - t_f)
    moving = phase.startswith("shift") or phase == "spring_loading"
    if fault in ("power_loss", "power_restore"):
        required = "EMERGENCY, cable at P by the spring"
        emergency_t = next((tk for tk, s in zip(t[after], tr["state"][after]) if s == State.EMERGENCY), None)
        detect = None if emergency_t is None else float(emergency_t - t_f)
        ok = st.state == State.EMERGENCY and cable_end <= 0.1e-3 and t_off is not None
    elif fault == "cable_blocked":
        if phase == "spring_loading":
            # blocked at P, where the P block holds it during loading anyway
            required = "the spring loads (the cable is held at P anyway)"
            ok = st.state == State.READY and st.spring_loaded
        elif moving:
            required = "overcurrent/stall/I2t trip, motor off"
            ok = bool(st.faults & (FaultBit.OVERCURRENT | FaultBit.STALL | FaultBit.OVERTEMPERATURE)) and t_off is not None
        else:
            required = "holds its gear (nothing asked to move)"
            ok = st.state == State.READY
    else:
        bit = FaultBit.CURRENT_SENSOR if fault == "current_sensor_open" else FaultBit.POSITION_SENSOR
        if fault == "position_sensor_stuck" and not moving:
            required = "undetectable at rest (a stuck reading looks good): holds, motor off"
            ok = t_off is not None
        else:
            required = f"motor off within {sensor_periods} periods, fault latched"
            ok = bool(st.faults & bit) and detect is not None and detect <= sensor_periods * period + 1e-9
    ok = ok and away <= coast_m
    return Row(fault, phase, required, observed, detect, bool(ok))


def run_matrix(faults=FAULTS, phases=tuple(PHASES)) -> list[Row]:
    return [run_case(f, p) for f in faults for p in phases]
