"""Discrete PI(D) with output saturation and explicit anti-windup.

The thesis's controller (6.2-6.4) is a PI saturated at +-12 V. Discretised here with the
integral term stored as its *contribution to the output* (``u_i``), so that a gain change
does not jump the output (bumpless), and with two anti-windup schemes:

``back_calculation``
    ``u_i += ki e dt + kb (u_sat - u_unsat) dt``  (Astrom & Hagglund, *Advanced PID
    control*, 3.5): the integral bleeds off while the output saturates;
``conditional``
    the integral is frozen while the output is saturated *and* the error would drive it
    further into saturation (conditional integration / clamping).

The integral contribution is also limited to ``+-i_limit`` (never to zero: a zero or
negative limit is rejected rather than silently disabling the I term). The derivative
acts on the measurement, filtered with a first-order time constant, so set-point steps
do not kick the output.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

ANTI_WINDUP_MODES = ("back_calculation", "conditional")


@dataclass(frozen=True)
class PidGains:
    """Gains of one operating condition. Units: kp V/m, ki V/(m s), kd V s/m."""

    kp: float
    ki: float
    kd: float = 0.0

    def __post_init__(self):
        for name in ("kp", "ki", "kd"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0.0:
                raise ValueError(f"PID gain {name} must be a finite number >= 0, got {value!r}")
        if self.kp == 0.0 and self.ki == 0.0:
            raise ValueError("PID gains kp and ki are both zero: the controller would do nothing")


class Pid:
    """PI(D) position controller.

    Parameters
    ----------
    gains : PidGains
    output_limit : float
        Saturation, ``|u| <= output_limit`` (V; the supply voltage).
    anti_windup : {"back_calculation", "conditional"}
    tracking_gain : float
        ``kb`` of back-calculation, 1/s (typ. ki/kp ... 1/Ti).
    integral_limit : float
        Bound of the integral contribution, V (> 0).
    derivative_filter_s : float
        Time constant of the derivative's low-pass, s (> 0 when kd > 0).
    """

    def __init__(self, gains: PidGains, output_limit: float, anti_windup: str = "back_calculation",
                 tracking_gain: float = 100.0, integral_limit: float | None = None,
                 derivative_filter_s: float = 1e-3):
        self.gains = gains
        self.set_limits(output_limit, anti_windup, tracking_gain, integral_limit, derivative_filter_s)
        self.reset()

    def set_limits(self, output_limit: float, anti_windup: str, tracking_gain: float,
                   integral_limit: float | None, derivative_filter_s: float) -> None:
        """Saturation, anti-windup and filter (the parameters of the class), validated; the
        controller's state is kept, the integral clamped to its new bound."""
        if anti_windup not in ANTI_WINDUP_MODES:
            raise ValueError(f"anti_windup must be one of {ANTI_WINDUP_MODES}, got {anti_windup!r}")
        for name, value in (("output_limit", output_limit), ("tracking_gain", tracking_gain),
                            ("derivative_filter_s", derivative_filter_s)):
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if integral_limit is None:
            integral_limit = output_limit
        if not math.isfinite(integral_limit) or integral_limit <= 0.0:
            raise ValueError(f"integral_limit must be a finite number > 0 (it bounds, never disables, "
                             f"the I term), got {integral_limit!r}")
        self.output_limit = output_limit
        self.anti_windup = anti_windup
        self.tracking_gain = tracking_gain
        self.integral_limit = integral_limit
        self.derivative_filter_s = derivative_filter_s
        if hasattr(self, "u_i"):
            self.u_i = max(-integral_limit, min(integral_limit, self.u_i))

    def set_output_limit(self, output_limit: float) -> None:
        """The saturation alone, each period if need be (the supply the bridge has now, V > 0)."""
        if not math.isfinite(output_limit) or output_limit <= 0.0:
            raise ValueError(f"output_limit must be a finite number > 0, got {output_limit!r}")
        self.output_limit = output_limit

    def reset(self, integral: float = 0.0) -> None:
        self.u_i = max(-self.integral_limit, min(self.integral_limit, integral))
        self._last_measurement: float | None = None
        self._d_filtered = 0.0
        self.output = 0.0
        self.saturated = False

    def set_gains(self, gains: PidGains) -> None:
        """Switch gains without an output jump: ``u_i`` is kept, so only the P/D terms change
        by the new gains' effect on the current error (the integral's contribution is bumpless)."""
        self.gains = gains

    def update(self, setpoint: float, measurement: float, dt_s: float) -> float:
        """One control period: the saturated output (V). ``dt_s == 0`` returns the last output."""
        if not (math.isfinite(setpoint) and math.isfinite(measurement)):
            raise ValueError(f"PID inputs must be finite, got setpoint={setpoint!r}, measurement={measurement!r}")
        if not math.isfinite(dt_s) or dt_s < 0.0:
            raise ValueError(f"dt_s must be a finite time >= 0, got {dt_s!r}")
        if dt_s == 0.0:
            return self.output
        g = self.gains
        error = setpoint - measurement
        # derivative on the measurement, first-order filtered
        if g.kd > 0.0 and self._last_measurement is not None:
            raw = -(measurement - self._last_measurement) / dt_s
            alpha = dt_s / (self.derivative_filter_s + dt_s)
            self._d_filtered += alpha * (raw - self._d_filtered)
        self._last_measurement = measurement
        u_p = g.kp * error
        u_d = g.kd * self._d_filtered
        unsat = u_p + self.u_i + u_d
        sat = max(-self.output_limit, min(self.output_limit, unsat))
        # integral update for the next period
        if self.anti_windup == "back_calculation":
            self.u_i += (g.ki * error + self.tracking_gain * (sat - unsat)) * dt_s
        else:
            pushing_further = (unsat > self.output_limit and error > 0.0) or (unsat < -self.output_limit and error < 0.0)
            if not pushing_further:
                self.u_i += g.ki * error * dt_s
        self.u_i = max(-self.integral_limit, min(self.integral_limit, self.u_i))
        self.saturated = sat != unsat
        self.output = sat
        return sat
