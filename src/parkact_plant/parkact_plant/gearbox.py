"""Gearbox resistant-force profiles: force on the cable vs cable position, per direction.

Thesis 3.3.3. A profile is a piecewise-linear table ``position_m -> force_n`` for each
direction of motion (``increasing``: P -> not-P, ``decreasing``: not-P -> P). A repeated
position makes a step (the force right of it is the second value). The force is a
resistance: it opposes the motion and, at rest, holds the cable like static friction.

Two table kinds are read from YAML:

``force_position``
    the table itself (the customer gearbox, eq. 3.9: ``F0 -> Fmax`` over ``X/2``, then ``F0``);
``torque_angle``
    resistant torque vs lever angle with lever arm ``b`` (the test gearbox):
    ``F = T / b`` and the two-chord approximation ``x = 2 b sin(alpha / 2)`` of the arc.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from parkact_common.params_io import ParameterError, Reader


@dataclass(frozen=True)
class GearboxProfile:
    """Resistant force tables of one gearbox (N vs m), one per direction."""

    name: str
    increasing_position_m: np.ndarray
    increasing_force_n: np.ndarray
    decreasing_position_m: np.ndarray
    decreasing_force_n: np.ndarray

    def force_n(self, position_m: float, direction: int) -> float:
        """Resistance magnitude at ``position_m`` moving in ``direction`` (+1 / -1)."""
        if direction >= 0:
            return table_lookup(self.increasing_position_m, self.increasing_force_n, position_m)
        return table_lookup(self.decreasing_position_m, self.decreasing_force_n, position_m)

    @property
    def stroke_m(self) -> float:
        return float(max(self.increasing_position_m[-1], self.decreasing_position_m[-1]))


def table_lookup(xs: np.ndarray, ys: np.ndarray, x: float) -> float:
    """Piecewise-linear, right-continuous at repeated abscissae, clamped at both ends."""
    n = len(xs)
    if x <= xs[0]:
        return float(ys[0])
    if x >= xs[n - 1]:
        return float(ys[n - 1])
    k = int(np.searchsorted(xs, x, side="right")) - 1
    x0, x1 = xs[k], xs[k + 1]
    if x1 <= x0:
        return float(ys[k + 1])
    return float(ys[k] + (ys[k + 1] - ys[k]) * (x - x0) / (x1 - x0))


def no_load() -> GearboxProfile:
    zero = np.zeros(2)
    xs = np.array([0.0, 1.0])
    return GearboxProfile("none", xs, zero, xs, zero)


def _check_table(name: str, xs: list[float], ys: list[float], what: str) -> None:
    if len(xs) != len(ys):
        raise ParameterError(f"parameter '{name}': {len(xs)} positions but {len(ys)} {what} values")
    if any(b < a for a, b in zip(xs, xs[1:])):
        raise ParameterError(f"parameter '{name}': positions must not decrease")
    if any(y < 0 for y in ys):
        raise ParameterError(f"parameter '{name}': a resistance cannot be negative")


def profile_from_params(name: str, reader: Reader) -> GearboxProfile:
    """Build a profile from its YAML group (``gearboxes.NAME``)."""
    kind = reader.choice("type", ("force_position", "torque_angle"))
    tables = {}
    for direction in ("increasing", "decreasing"):
        if kind == "force_position":
            xs = reader.numbers(f"{direction}_position_m", 2)
            fs = reader.numbers(f"{direction}_force_n", 2)
            _check_table(f"{reader._section}.{direction}_position_m", xs, fs, "force")
        else:
            b = reader.positive("lever_arm_m")
            angles = reader.numbers(f"{direction}_angle_deg", 2)
            torques = reader.numbers(f"{direction}_torque_nm", 2)
            _check_table(f"{reader._section}.{direction}_angle_deg", angles, torques, "torque")
            if max(abs(a) for a in angles) >= 180.0:
                raise ParameterError(f"parameter '{reader._section}.{direction}_angle_deg': angles must be below 180 deg")
            xs = [lever_displacement_m(b, math.radians(a)) for a in angles]
            fs = [t / b for t in torques]
        tables[direction] = (np.asarray(xs), np.asarray(fs))
    return GearboxProfile(name, *tables["increasing"], *tables["decreasing"])


def lever_displacement_m(lever_arm_m: float, angle_rad: float) -> float:
    """Cable displacement for a lever rotation: two chords, ``x = 2 b sin(alpha / 2)`` (3.3.3)."""
    return 2.0 * lever_arm_m * math.sin(angle_rad / 2.0)
