"""Reference generator: the position setpoint moved to the target on a trapezoidal profile.

A PI(D) that is handed a 12 mm step runs the motor flat out and only starts braking once
the error is small: with this motor's inertia that means overshoot, or gains so soft that
the shift is slow. Moving the setpoint instead at a speed ``v_max``, acceleration ``a_max``
and deceleration ``d_max`` the actuator can follow (braking: on the slower of the thesis's
motor sets) gives the loop a braking curve to track; the PI then only corrects the tracking
error. The profile is the minimum-time trajectory under those limits (bang-bang in
acceleration).
"""
from __future__ import annotations

import math


class TrapezoidalProfile:
    """Setpoint ``x(t)`` from ``start_m`` to ``target_m`` with ``|v| <= v_max``, accelerating at
    ``a_max`` and braking at ``d_max`` (default ``a_max``).

    A motor accelerates a shift at its full voltage far harder than it can brake the same
    mass against the gearbox on the weaker motor set: the two limits are separate, so the
    reference is not held back by the braking one while it accelerates.

    Parameters
    ----------
    v_max_m_s, a_max_m_s2, d_max_m_s2 : float
        Speed (m/s), acceleration and deceleration (m/s^2) limits (> 0).
    """

    def __init__(self, start_m: float, target_m: float, t0_s: float, v_max_m_s: float, a_max_m_s2: float,
                 d_max_m_s2: float | None = None):
        d_max_m_s2 = a_max_m_s2 if d_max_m_s2 is None else d_max_m_s2
        if not all(x > 0 and math.isfinite(x) for x in (v_max_m_s, a_max_m_s2, d_max_m_s2)):
            raise ValueError("profile limits must be finite and > 0")
        self.start_m = start_m
        self.target_m = target_m
        self.t0_s = t0_s
        self.sign = 1.0 if target_m >= start_m else -1.0
        d = abs(target_m - start_m)
        a, b = a_max_m_s2, d_max_m_s2
        # distance to reach v and brake from it: v^2/2a + v^2/2b
        if v_max_m_s * v_max_m_s * (0.5 / a + 0.5 / b) >= d:      # triangular: never reaches v_max
            v_peak = math.sqrt(2.0 * d * a * b / (a + b))
            t_cruise = 0.0
        else:
            v_peak = v_max_m_s
            t_cruise = (d - v_peak * v_peak * (0.5 / a + 0.5 / b)) / v_peak
        self.a, self.b = a, b
        self.t_acc = v_peak / a
        self.t_dec = v_peak / b
        self.t_cruise = t_cruise
        self.v_peak = v_peak
        self.distance_m = d
        self.duration_s = self.t_acc + t_cruise + self.t_dec
        self._tau = 0.0                      # profile time, held while the actuator lags

    def advance(self, dt_s: float, measured_m: float, max_lag_m: float) -> float:
        """Move the profile on by ``dt_s`` and return the setpoint, unless the actuator lags the
        setpoint by more than ``max_lag_m``: then the profile waits for it (time scaling), so a
        blocked or slow actuator never leaves the loop with a large step to catch up on."""
        if self.sign * (self.position(self.t0_s + self._tau) - measured_m) <= max_lag_m:
            self._tau += dt_s
        return self.position(self.t0_s + self._tau)

    def position(self, t_s: float) -> float:
        """Setpoint at time ``t_s`` (m); the target from ``t0 + duration`` on."""
        t = t_s - self.t0_s
        ta, tc, v = self.t_acc, self.t_cruise, self.v_peak
        if t <= 0.0:
            s = 0.0
        elif t < ta:
            s = 0.5 * self.a * t * t
        elif t < ta + tc:
            s = 0.5 * self.a * ta * ta + v * (t - ta)
        elif t < self.duration_s:
            td = self.duration_s - t
            s = self.distance_m - 0.5 * self.b * td * td
        else:
            return self.target_m
        return self.start_m + self.sign * s
