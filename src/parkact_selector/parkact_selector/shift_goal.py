"""One Shift goal followed through the controller's status, without ROS.

A goal is accepted only after :func:`parkact_selector.validation.validate` (so the controller
was neither in FAULT nor EMERGENCY then, and any such status later is this goal's failure).
Each status after acceptance either keeps it going (feedback) or ends it: READY in the asked
gear once the controller has taken the request (or at once, if it was already there), FAULT or
EMERGENCY. Its duration counts actuator time, from the status entering SHIFTING to the end.
"""
from __future__ import annotations

from dataclasses import dataclass

from parkact_common.codes import Gear, State


@dataclass
class Outcome:
    success: bool
    message: str
    gear: int
    position_m: float
    duration_s: float


class ShiftGoal:
    """Follows one goal for ``gear``; feed it every status with :meth:`on_status`."""

    def __init__(self, gear: Gear, already_there: bool):
        self.gear = Gear(gear)
        self.started = already_there
        self._shift_start_s: float | None = None

    def on_status(self, state: int, gear: int, target_gear: int, position_m: float, message: str,
                  stamp_s: float) -> Outcome | None:
        """The outcome this status settles, or None while the shift goes on."""
        if target_gear == self.gear and state != State.READY:
            self.started = True                    # the controller has taken the request
            if state == State.SHIFTING and self._shift_start_s is None:
                self._shift_start_s = stamp_s
        if state in (State.FAULT, State.EMERGENCY):
            return Outcome(False, f"failed: {message}", gear, position_m, self._duration(stamp_s))
        if self.started and state == State.READY and gear == self.gear and target_gear == self.gear:
            return Outcome(True, f"in {self.gear.name}", gear, position_m, self._duration(stamp_s))
        return None

    def _duration(self, stamp_s: float) -> float:
        return 0.0 if self._shift_start_s is None else stamp_s - self._shift_start_s
