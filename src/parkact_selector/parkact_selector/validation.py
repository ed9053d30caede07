"""The selector's rule for a driver's request, without ROS.

A request is forwarded only when its gear code is one this actuator supports and the
controller's last reported state allows it. P is accepted whenever the actuator can move
(thesis 2.2: fail to P); not-P needs the spring loaded and no fault.
"""
from __future__ import annotations

from parkact_common.codes import SUPPORTED_GEARS, Gear, State, check_requested_gear


def validate(gear_code: int, state: State | None, spring_loaded: bool,
             supported=SUPPORTED_GEARS) -> tuple[bool, str]:
    gear, why = check_requested_gear(gear_code, supported)
    if gear is None:
        return False, why
    if state is None:
        return False, "refused: no status from the controller yet"
    if state == State.FAULT:
        return False, "refused: the controller is in FAULT; reset it first"
    if state == State.EMERGENCY:
        return False, "refused: EMERGENCY, the spring returns the cable to P; reset first"
    if gear != Gear.P and (state in (State.BOOT, State.SPRING_LOADING) or not spring_loaded):
        return False, "refused: spring loading in progress"
    return True, f"accepted: {gear.name}"
