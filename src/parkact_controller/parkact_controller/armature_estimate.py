"""The armature's resistance, inductance and back-emf constant, estimated while the motor runs.

Across the automotive range the winding's resistance moves by a factor 1.6 (copper at -40 and
+85 degC, and the thesis's two motor sets) and the magnets' torque constant by 25 %: the
braking a shift can count on moves with both. Every driven period the armature's voltage
equation, averaged over the period,

``u = R i + L di/dt + k_e v``                                  (thesis 3.1, eq. 3.1 with E = k_v omega)

holds for the voltage the bridge applied ``u`` (V: the last command, within the supply), the
measured current ``i`` (A: the mean of the period's two samples), its change ``di/dt`` (A/s),
and the drive runner's mean speed ``v`` (m/s: the position's change over the period), with
``k_e`` the back-emf constant at the runner (V s/m, equal to the force constant in N/A).
A Kalman filter on ``(R, L, k_e)`` as a slow random walk (recursive least squares with
process noise; Ljung, *System Identification*, 2nd ed., ch. 11) tracks them: each counted
period the parameters' covariance grows by the walk's variance (the winding warms, R follows),
and the measurement ``u`` carries ``noise_v`` (the pot's quantisation seen through ``k_e``).
Unlike exponential forgetting, a stretch of steady running does not inflate the covariance
exponentially in the directions it does not excite. (The spring loading is such a stretch:
slow, at a steady current, it shows ``R i + k_e v`` and little else, and teaches ``k_e``
poorly; a shift's acceleration, the current falling from the stall value as the speed rises,
separates the three within a few tens of periods.) A prediction error beyond ``gate_sigma``
standard deviations is clipped: a period the equation does not describe (the runner
striking the latch) moves the estimate little.

No ROS here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class EstimatorParams:
    """``braking_curve.estimator`` of ``config/controller.yaml``: the prior (the chosen set at
    20 degC) and its standard deviations, the random walk, the equation's noise and the gate,
    the least current a period must carry to count, and the bounds an estimate is held within."""

    resistance_ohm: float
    inductance_h: float
    back_emf_v_s_per_m: float
    resistance_sigma_ohm: float
    inductance_sigma_h: float
    back_emf_sigma_v_s_per_m: float
    resistance_walk_ohm: float        # the random walk's standard deviation per counted period
    inductance_walk_h: float
    back_emf_walk_v_s_per_m: float
    noise_v: float                    # the voltage equation's residual per period (V, 1 sigma)
    gate_sigma: float                 # a prediction error beyond this many sigma is clipped
    min_current_a: float
    resistance_range_ohm: tuple[float, float]
    inductance_range_h: tuple[float, float]
    back_emf_range_v_s_per_m: tuple[float, float]


class ArmatureEstimator:
    """A Kalman filter (a random-walk recursive least squares) on ``u = R i + L di/dt + k_e v``.

    Parameters
    ----------
    params : EstimatorParams
    """

    def __init__(self, params: EstimatorParams):
        self.p = params
        self.reset()

    def reset(self) -> None:
        p = self.p
        self._theta = [p.resistance_ohm, p.inductance_h, p.back_emf_v_s_per_m]
        self._cov = [[p.resistance_sigma_ohm ** 2, 0.0, 0.0], [0.0, p.inductance_sigma_h ** 2, 0.0],
                     [0.0, 0.0, p.back_emf_sigma_v_s_per_m ** 2]]
        self.updates = 0
        self._last: tuple[float, float, float] | None = None

    def observe(self, t_s: float, position_m: float | None, current_a: float | None,
                applied_v: float | None) -> None:
        """One period's samples; ``applied_v``: what the bridge applied since the last call
        (None: the bridge was open, or its voltage is not known: nothing is learnt)."""
        if position_m is None or current_a is None or not (math.isfinite(position_m) and math.isfinite(current_a)):
            self._last = None
            return
        last, self._last = self._last, (t_s, position_m, current_a)
        if last is None or applied_v is None or not math.isfinite(applied_v):
            return
        dt = t_s - last[0]
        if dt <= 0.0:
            return
        i_mean = 0.5 * (current_a + last[2])
        if abs(i_mean) < self.p.min_current_a:
            return                     # at rest the equation says nothing (and would wind up the covariance)
        if position_m == last[1]:
            # a reading that did not change: a stalled motor, or a stuck pot under a turning one,
            # whose period would teach R = u/i and hide the fault from the supervisor's
            # stuck-sensor rule, which reads this estimate
            return
        self._update((i_mean, (current_a - last[2]) / dt, (position_m - last[1]) / dt), applied_v)

    def _update(self, phi: tuple[float, float, float], y: float) -> None:
        p = self.p
        cov = self._cov
        for r, walk in enumerate((p.resistance_walk_ohm, p.inductance_walk_h, p.back_emf_walk_v_s_per_m)):
            cov[r][r] += walk * walk
        pphi = [sum(cov[r][c] * phi[c] for c in range(3)) for r in range(3)]
        denom = p.noise_v * p.noise_v + sum(phi[r] * pphi[r] for r in range(3))
        gain = [x / denom for x in pphi]
        # the innovation's spread is sqrt(denom): wide while the estimate is uncertain (learning
        # from the prior is not slowed), a few noise_v once it has settled
        err = y - sum(self._theta[r] * phi[r] for r in range(3))
        bound = p.gate_sigma * math.sqrt(denom)
        err = max(-bound, min(bound, err))
        self._theta = [self._theta[r] + gain[r] * err for r in range(3)]
        self._cov = [[cov[r][c] - gain[r] * pphi[c] for c in range(3)] for r in range(3)]
        self.updates += 1

    @property
    def resistance_ohm(self) -> float:
        lo, hi = self.p.resistance_range_ohm
        return min(max(self._theta[0], lo), hi)

    @property
    def inductance_h(self) -> float:
        lo, hi = self.p.inductance_range_h
        return min(max(self._theta[1], lo), hi)

    @property
    def back_emf_v_s_per_m(self) -> float:
        lo, hi = self.p.back_emf_range_v_s_per_m
        return min(max(self._theta[2], lo), hi)
