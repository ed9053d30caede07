"""Temperature: the motor's parameters at an ambient temperature, and the winding's heating.

The thesis tuned and tested at room temperature. A part in a car sees -40 ... +85 degC
(issue "automotive operating range"); this module moves the parameters there:

- winding resistance, copper: ``R(T) = R20 (1 + alpha (T - 20 degC))``, ``alpha = 0.00393 / K``;
- torque constant (= back-emf constant): ``kt(T) = kt20 (1 + beta_m (T - 20 degC))``, the
  magnets' remanence coefficient (assumed ferrite, ``config/plant.yaml`` ``thermal``);
- friction (grease): a factor per temperature band, applied to the static and dynamic friction
  of both runners (assumed values, ``thermal.cold_friction``);
- the winding's own temperature, one thermal time constant (lumped, first order):
  ``C dT/dt = P_cu - (T - T_amb) / R_th``, ``C = tau / R_th``, ``P_cu = i^2 R(T)``.

``motor.resistance_ohm`` and ``torque_constant_nm_per_a`` are the 20 degC values; numbers live in
``config/plant.yaml``, this module holds the equations only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

REFERENCE_C = 20.0      # the temperature R20 and kt20 are given at (datasheet convention)


@dataclass(frozen=True)
class ThermalParams:
    """``config/plant.yaml`` ``thermal``: ambient, coefficients, the winding's RC."""

    ambient_c: float
    copper_alpha_per_k: float
    magnet_kt_coeff_per_k: float
    cold_friction_below_c: tuple[float, ...]     # band upper edges, ascending
    cold_friction_factor: tuple[float, ...]      # the factor below each edge (the first band wins)
    winding_resistance_k_per_w: float
    winding_time_constant_s: float
    winding_limit_c: float

    @property
    def winding_capacity_j_per_k(self) -> float:
        return self.winding_time_constant_s / self.winding_resistance_k_per_w


def resistance_at(r20_ohm: float, temperature_c: float, alpha_per_k: float) -> float:
    """Copper winding resistance at ``temperature_c``: ``R20 (1 + alpha (T - 20))`` (ohm)."""
    return r20_ohm * (1.0 + alpha_per_k * (temperature_c - REFERENCE_C))


def torque_constant_at(kt20: float, temperature_c: float, coeff_per_k: float) -> float:
    """Torque (= back-emf) constant at the magnets' temperature (N m / A)."""
    return kt20 * (1.0 + coeff_per_k * (temperature_c - REFERENCE_C))


def friction_factor(p: ThermalParams, temperature_c: float) -> float:
    """The grease's friction factor at ``temperature_c`` (1 above the coldest band's edge)."""
    for edge_c, factor in zip(p.cold_friction_below_c, p.cold_friction_factor):
        if temperature_c < edge_c:
            return factor
    return 1.0


class WindingThermal:
    """The winding's temperature, first order, heated by the copper losses it is given.

    ``heat(copper_j, dt_s)`` integrates ``C dT/dt = P - (T - T_amb) / R_th`` exactly over
    ``dt_s`` for the constant power ``P = copper_j / dt_s`` (a long step cannot overshoot).
    """

    def __init__(self, p: ThermalParams):
        self.p = p
        self.temperature_c = p.ambient_c

    def heat(self, copper_j: float, dt_s: float) -> float:
        p = self.p
        steady_c = p.ambient_c + copper_j / dt_s * p.winding_resistance_k_per_w
        self.temperature_c = steady_c + (self.temperature_c - steady_c) * math.exp(-dt_s / p.winding_time_constant_s)
        return self.temperature_c
