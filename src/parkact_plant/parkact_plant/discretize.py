"""Exact zero-order-hold discretisation of the motor's linear part.

With ``z = [i, omega, r]`` and ``u = [V, T_ext]`` held over ``dt``:

    dz/dt = A z + B u,   A = [[-R/L, -kv/L, 0], [kt/J, -beta/J, 0], [0, tr, 0]],
                         B = [[1/L, 0], [0, -1/J], [0, 0]]

(eqs. 3.1, 3.2 and the transmission 3.2), so ``z(t+dt) = Ad z + Bd u`` with
``[[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] dt)``. Unlike the thesis's backward Euler
this has no step-size error for constant inputs, which lets the averaged model take
substeps much longer than ``tau_a``.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm


def motor_matrices(resistance_ohm: float, inductance_h: float, kt: float, inertia_kg_m2: float,
                   viscous: float, ratio_m_per_rad: float) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([
        [-resistance_ohm / inductance_h, -kt / inductance_h, 0.0],
        [kt / inertia_kg_m2, -viscous / inertia_kg_m2, 0.0],
        [0.0, ratio_m_per_rad, 0.0],
    ])
    b = np.array([[1.0 / inductance_h, 0.0], [0.0, -1.0 / inertia_kg_m2], [0.0, 0.0]])
    return a, b


def zoh(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) of ``dz/dt = A z + B u`` for ``u`` held over ``dt_s``."""
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a
    aug[:n, n:] = b
    e = expm(aug * dt_s)
    return np.ascontiguousarray(e[:n, :n]), np.ascontiguousarray(e[:n, n:])


def held_rotor(resistance_ohm: float, inductance_h: float, dt_s: float) -> tuple[float, float]:
    """``i+ = a i + b V`` with the rotor held (no back-emf): the exact R-L step."""
    a = math.exp(-resistance_ohm * dt_s / inductance_h)
    return a, (1.0 - a) / resistance_ohm
