"""A shift's speed command from the distance left: the braking curve of the motor as it is now.

The fastest shift drives at full voltage and brakes as hard as the motor may at the last
moment (bang-bang, the bench's yardstick). A reference fixed in time cannot follow it across
the automotive range: the braking the motor can give moves by a factor two with the supply,
the winding's temperature and the motor set, and a reference that brakes where the weakest
motor must is 1.2-1.6 x slower than bang-bang everywhere else. Here the speed command is a
function of the distance ``e`` still to go: the speed from which the motor, braking within
the current limit, stops just there (a proximate time-optimal servo: Workman, *Adaptive
proximate time-optimal servomechanisms*, PhD thesis, Stanford 1987; Franklin, Powell and
Workman, *Digital Control of Dynamic Systems*, 3rd ed.). Braking plugs the motor with the supply reversed:
its current ``(V_s + k_e v) / R`` is capped at ``I_lim``, and the runner decelerates at

``a(v) = c min(I_lim, (V_s + k_e v) / R),   c = margin k_e / m_eff``

(``m_eff``: the motor's inertia seen at the runner; ``margin`` < 1 keeps the curve inside
what the motor can do with the load's and the estimate's spread, and the speed loop some
authority; it is smaller for a slower winding, ``margin = m_0 - s L/R``: a current that follows
the voltage in L/R overshoots a curve the winding of no inductance would hold). The stopping distance from
``v`` is ``d(v) = integral_0^v u / a(u) du``; below ``v* = (R I_lim - V_s) / k_e`` the
current is voltage-bound and ``a`` is linear in ``v``, above it constant, so ``d`` has a closed
form in both and the command ``v_cmd(e) = d^-1(e - v t_d)`` (``t_d``: the delay before the
braking current is there, the winding's ``L / R`` and the speed estimate's lag) is found by a
few Newton steps. Near the target the curve's slope goes to infinity; there the command is
linear, ``v_cmd = k_1 e``, wherever that is the smaller. (An integral of the distance left on
that stretch, against static friction, overshot and limit-cycled on the 5.2 mH set: the stop
condition's band ends the move instead, as with the PID.)

No ROS here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class BrakingCurveParams:
    """``braking_curve`` of ``config/controller.yaml``."""

    margin: float                     # of the motor's braking acceleration the curve counts on ...
    margin_drop_per_ms_l_over_r: float  # ... less this per ms of the winding's L/R
    effective_mass_kg: float          # J_motor / (screw lead / gear ratio)^2: the motor's inertia at the runner
    speed_gain_v_s_per_m: float       # k_v: volts per m/s of speed error
    end_gain_per_s: float             # k_1: the linear end-game, speed per distance to go
    delay_s: float                    # t_d beyond L / R: the speed estimate's lag
    current_loop_time_constant_s: float   # T_c: the current follows its command in about this
    stop_max_speed_m_s: float         # the stop's hold starts in the band only this slow ...
    stop_max_speed_away_m_s: float    # ... and, moving away from the target, only this slow

    def margin_at(self, l_over_r_s: float) -> float:
        """The margin for a winding of electrical time constant ``l_over_r_s`` (s)."""
        return self.margin - self.margin_drop_per_ms_l_over_r * l_over_r_s * 1e3


def stopping_distance_m(v_m_s: float, supply_v: float, r_ohm: float, limit_a: float, ke_v_s_per_m: float,
                        accel_per_a: float) -> float:
    """``d(v)`` of the module's doc (m) for ``v >= 0``."""
    v_star = (r_ohm * limit_a - supply_v) / ke_v_s_per_m
    a_lim = accel_per_a * limit_a
    if v_star <= 0.0:
        return v_m_s * v_m_s / (2.0 * a_lim)
    alpha, beta = accel_per_a * supply_v / r_ohm, accel_per_a * ke_v_s_per_m / r_ohm

    def voltage_bound(u):
        return u / beta - alpha / (beta * beta) * math.log1p(beta * u / alpha)
    if v_m_s <= v_star:
        return voltage_bound(v_m_s)
    return voltage_bound(v_star) + (v_m_s * v_m_s - v_star * v_star) / (2.0 * a_lim)


def braking_speed_m_s(distance_m: float, supply_v: float, r_ohm: float, limit_a: float, ke_v_s_per_m: float,
                      accel_per_a: float) -> float:
    """``d^-1(distance)`` (m/s): the speed from which braking stops in ``distance_m`` >= 0."""
    if distance_m <= 0.0:
        return 0.0
    v_star = (r_ohm * limit_a - supply_v) / ke_v_s_per_m
    a_lim = accel_per_a * limit_a
    if v_star <= 0.0:
        return math.sqrt(2.0 * a_lim * distance_m)
    d_star = stopping_distance_m(v_star, supply_v, r_ohm, limit_a, ke_v_s_per_m, accel_per_a)
    if distance_m >= d_star:
        return math.sqrt(v_star * v_star + 2.0 * a_lim * (distance_m - d_star))
    # voltage-bound: d'(v) = v / a(v) > 0 and d is convex; Newton from the constant-deceleration guess
    alpha, beta = accel_per_a * supply_v / r_ohm, accel_per_a * ke_v_s_per_m / r_ohm
    v = min(v_star, math.sqrt(2.0 * alpha * distance_m))
    for _ in range(6):
        f = stopping_distance_m(v, supply_v, r_ohm, limit_a, ke_v_s_per_m, accel_per_a) - distance_m
        v = min(v_star, max(0.0, v - f * (alpha + beta * v) / max(v, 1e-9)))
    return v


class BrakingCurve:
    """The speed command and the voltage that follows it: ``u = k_e v_cmd + k_v (v_cmd - v)``
    (the back-emf of the commanded speed, and a speed loop); the caller saturates it and
    limits the current."""

    def __init__(self, params: BrakingCurveParams):
        self.p = params

    def speed_command_m_s(self, error_m: float, speed_m_s: float, supply_v: float, r_ohm: float, l_h: float,
                          limit_a: float, ke_v_s_per_m: float) -> float:
        p = self.p
        delay_s = p.delay_s + l_h / r_ohm
        ahead = max(0.0, abs(error_m) - abs(speed_m_s) * delay_s)
        curve = braking_speed_m_s(ahead, supply_v, r_ohm, limit_a, ke_v_s_per_m,
                                  p.margin_at(l_h / r_ohm) * ke_v_s_per_m / p.effective_mass_kg)
        return math.copysign(min(curve, p.end_gain_per_s * abs(error_m)), error_m)

    def voltage(self, error_m: float, speed_m_s: float, supply_v: float, r_ohm: float, l_h: float,
                limit_a: float, ke_v_s_per_m: float, current_a: float | None = None) -> float:
        """``u = k_e v_cmd + k_v (v_cmd - v) + (L / T_c) (i_cmd - i)`` (V).

        The first two terms are the speed loop; in steady state they ask the current
        ``i_cmd = (k_e + k_v) (v_cmd - v) / R`` (A). A winding follows a voltage in ``L / R``
        (up to 6 ms for the 5.2 mH set cold): the last term drives the measured current ``i`` to
        ``i_cmd`` in about ``T_c`` instead, a proportional current loop of gain ``L / T_c``
        (ohm) on the estimated ``L`` (next to nothing for the chosen set's 0.18 mH). None for
        ``current_a``: the speed loop alone."""
        p = self.p
        v_cmd = self.speed_command_m_s(error_m, speed_m_s, supply_v, r_ohm, l_h, limit_a, ke_v_s_per_m)
        u = ke_v_s_per_m * v_cmd + p.speed_gain_v_s_per_m * (v_cmd - speed_m_s)
        if current_a is not None:
            i_cmd = (ke_v_s_per_m + p.speed_gain_v_s_per_m) * (v_cmd - speed_m_s) / r_ohm
            u += l_h / p.current_loop_time_constant_s * (i_cmd - current_a)
        return u
