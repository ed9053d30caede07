"""Simulation time paced to the wall clock at a real-time factor (no ROS here).

A lockstep simulation advances when the controller answers; left alone it runs as fast as the
processes can exchange messages (2-3x real time here). Paced, each sample goes out no earlier
than ``anchor_wall + (t_sim - anchor_sim) / real_time_factor``, as Gazebo's
``real_time_factor`` does: a user sees the actuator move at the speed it would, and a process
that is descheduled only slows the simulation, since every timeout runs on simulation time.
"""
from __future__ import annotations

import time


class Pacer:
    """Hold simulation time ``t_sim`` to the wall clock at ``real_time_factor``.

    Parameters
    ----------
    real_time_factor : float
        Simulated seconds per wall-clock second; 0 (or inf) runs unpaced, as fast as it can.
    max_lag_s : float
        Behind by up to this much wall time (a stall), the following samples go out at once
        until the run is back on its schedule; behind by more, the schedule starts afresh from
        now (a *slip*: the simulation ran slower than asked for that long, and says so).
    clock, sleep
        Wall clock (s) and sleep; for tests.
    """

    def __init__(self, real_time_factor: float, max_lag_s: float, clock=time.perf_counter, sleep=time.sleep):
        if not max_lag_s > 0.0:
            raise ValueError("max_lag_s must be > 0")
        self.max_lag_s = max_lag_s
        self.clock, self.sleep = clock, sleep
        self.real_time_factor = 0.0
        self.slips = 0
        self.slipped_s = 0.0          # wall time given up by the slips
        self.slept_s = 0.0
        self._first = None            # (wall, sim) of the first paced sample: for the achieved factor
        self._last = None
        self.set_factor(real_time_factor)

    @property
    def paced(self) -> bool:
        return 0.0 < self.real_time_factor < float("inf")

    def set_factor(self, real_time_factor: float) -> None:
        """A new factor takes effect from the next sample (the schedule is re-anchored there)."""
        if not real_time_factor >= 0.0:        # (NaN too)
            raise ValueError(f"real_time_factor {real_time_factor} must be >= 0 (0: unpaced)")
        self.real_time_factor = float(real_time_factor)
        self._anchor = None
        self._first = None

    def wait(self, t_sim_s: float) -> float:
        """Block until sample time ``t_sim_s`` is due on the wall clock; return the seconds slept."""
        if not self.paced:
            return 0.0
        now = self.clock()
        if self._anchor is None:
            self._anchor = (now, t_sim_s)
            self._first = self._first or (now, t_sim_s)
            self._last = (now, t_sim_s)
            return 0.0
        due = self._anchor[0] + (t_sim_s - self._anchor[1]) / self.real_time_factor
        ahead = due - now
        slept = 0.0
        if ahead > 0.0:
            self.sleep(ahead)
            slept = ahead
            self.slept_s += ahead
        elif -ahead > self.max_lag_s:
            self.slips += 1
            self.slipped_s += -ahead
            self._anchor = (now, t_sim_s)
        self._last = (self.clock(), t_sim_s)
        return slept

    def achieved_factor(self) -> float:
        """Simulated over wall time since pacing (last) started; NaN before two samples."""
        if self._first is None or self._last is None or self._last[0] <= self._first[0]:
            return float("nan")
        return (self._last[1] - self._first[1]) / (self._last[0] - self._first[0])

    def figures(self) -> dict:
        return {"real_time_factor": self.real_time_factor, "achieved_real_time_factor": self.achieved_factor(),
                "pacing_slips": self.slips, "pacing_slipped_s": self.slipped_s}
