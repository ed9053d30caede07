"""One Shift goal followed through the controller's status, without ROS.

A goal is accepted only after :func:`parkact_selector.validation.validate` (so the controller
was neither in FAULT nor EMERGENCY then, and any such status later is this goal's failure).
Each status after acceptance either keeps it going (feedback) or ends it: READY in the asked
gear once the controller has taken the request (or at once, if it was already there), FAULT or
EMERGENCY. Its duration counts actuator time, from the status entering SHIFTING to the end,
each dated by the status's ``state_since`` (when the controller entered the state), so a
subscriber that lost statuses (starved: their depth is 10, the 20 Hz ones go on) still times
the shift exactly; and a READY in the gear entered after the goal was sent ends it even when
every status of its shift was lost (its duration then NaN: unknown, not 0). A status stamped
before the newest one when the goal was sent is from before it: a reader with a backlog takes
such statuses late, and they neither start nor end the goal.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from parkact_common.codes import Gear, State


def entered_at_s(stamp_s: float, state_since_s: float | None) -> float:
    """When a status's state was entered: its ``state_since`` (s), or its stamp where that is
    not given (None or 0) or lies after the stamp."""
    return state_since_s if state_since_s and 0.0 < state_since_s <= stamp_s else stamp_s


@dataclass
class Outcome:
    success: bool
    message: str
    gear: int
    position_m: float
    duration_s: float


class ShiftGoal:
    """Follows one goal for ``gear``; feed it every status with :meth:`on_status`."""

    def __init__(self, gear: Gear, already_there: bool, sent_after_s: float | None = None):
        """``sent_after_s``: the stamp of the newest status when the goal was sent (None: none
        yet); a state entered after it is news of this goal."""
        self.gear = Gear(gear)
        self.started = already_there
        self._sent_after_s = sent_after_s
        self._shift_start_s: float | None = None

    def on_status(self, state: int, gear: int, target_gear: int, position_m: float, message: str,
                  stamp_s: float, state_since_s: float | None = None) -> Outcome | None:
        """The outcome this status settles, or None while the shift goes on. ``state_since_s``:
        when the controller entered ``state`` (None, or 0: not given; the stamp stands in)."""
        if self._sent_after_s is not None and stamp_s < self._sent_after_s:
            # from before the goal, taken late (a reader with a backlog): a fault reset since,
            # or the last shift's states, are not this goal's
            return None
        since_s = entered_at_s(stamp_s, state_since_s)
        if target_gear == self.gear and state != State.READY:
            self.started = True                    # the controller has taken the request
            if state == State.SHIFTING and self._shift_start_s is None:
                self._shift_start_s = since_s
        if state in (State.FAULT, State.EMERGENCY):
            return Outcome(False, f"failed: {message}", gear, position_m, self._duration(since_s))
        in_gear = state == State.READY and gear == self.gear and target_gear == self.gear
        if in_gear and not self.started and self._sent_after_s is not None and since_s > self._sent_after_s:
            # READY again since the goal was sent: its shift happened unseen, its start unknown
            return Outcome(True, f"in {self.gear.name}", gear, position_m, math.nan)
        if self.started and in_gear:
            return Outcome(True, f"in {self.gear.name}", gear, position_m, self._duration(since_s))
        return None

    def _duration(self, stamp_s: float) -> float:
        # (0: the goal found the actuator in its gear, or failed before its shift began)
        return 0.0 if self._shift_start_s is None else stamp_s - self._shift_start_s
