"""Step-response figures of a move, one definition for the closed-loop benchmarks and for the
report of a recording (thesis 6.4: rise time, settling time, overshoot per movement)."""
from __future__ import annotations

import math

import numpy as np


def settle_time(t_s: np.ndarray, x_m: np.ndarray, target_m: float, band_m: float) -> float:
    """Time of the first sample from which ``x`` stays within ``band_m`` of ``target_m``, from
    ``t_s[0]``; inf when the last sample is still outside (not settled)."""
    outside = np.where(np.abs(np.asarray(x_m) - target_m) > band_m)[0]
    if not len(outside):
        return 0.0
    if outside[-1] + 1 >= len(t_s):
        return math.inf
    return float(t_s[outside[-1] + 1] - t_s[0])


def overshoot_fraction(x_m: np.ndarray, start_m: float, target_m: float) -> float:
    """How far ``x`` went beyond ``target_m``, in the direction of the move, as a fraction of the
    move ``|target - start|`` (0 when it never passed the target)."""
    move = target_m - start_m
    if move == 0.0:
        return 0.0
    beyond = (np.max(x_m) - target_m) if move > 0 else (target_m - np.min(x_m))
    return max(0.0, float(beyond)) / abs(move)


def rise_time(t_s: np.ndarray, x_m: np.ndarray, start_m: float, target_m: float) -> float:
    """10 % to 90 % of the move."""
    frac = (np.asarray(x_m) - start_m) / (target_m - start_m)
    return float(t_s[np.argmax(frac >= 0.9)] - t_s[np.argmax(frac >= 0.1)])
