"""Closed-loop shift metrics, the time-optimal (bang-bang) reference, and the PI(D) tuner.

Definitions (thesis 6.2, issue "PI position control"):

- settle time: from the request until the cable stays within ``band_m`` of the target;
- bang-bang time: full ``+V`` then full ``-V`` from the best switching instant until the motor
  stops, so that the cable first comes to rest at the target: the fastest the actuator can
  do it on the same model, the yardstick for the PI;
- overshoot: beyond the target, as a fraction of the stroke; final error at the end.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from parkact_common.codes import Gear, State
from parkact_controller.actuator import ActuatorController
from parkact_controller.params import ControllerParams, load_controller_params
from parkact_plant.params import PlantParams, load_plant_params
from parkact_plant.plant import Plant

from .closed_loop import ClosedLoop, ready_in
from .metrics import overshoot_fraction, settle_time


@dataclass(frozen=True)
class ShiftMetrics:
    settle_s: float
    overshoot_frac: float
    final_error_m: float
    reached: bool
    peak_current_a: float


def spring_loading(plant_params: PlantParams, controller_params: ControllerParams) -> tuple[float, float]:
    """(time until the latch holds, peak current) of the power-up spring loading, closed loop."""
    loop = ClosedLoop(Plant(plant_params), ActuatorController(controller_params))
    tr = loop.run(1.0, until=lambda lp: lp.plant.truth.latched)
    return loop.t_s, float(np.abs(tr["current"]).max())


def shift_metrics(plant_params: PlantParams, controller_params: ControllerParams, gear: Gear,
                  band_m: float = 0.1e-3, horizon_s: float = 0.6, tail_s: float = 0.1) -> ShiftMetrics:
    """Start latched in the other gear, ask for ``gear``, measure (see the module doc)."""
    start_m = controller_params.p_m if gear == Gear.NOT_P else controller_params.not_p_m
    target = controller_params.not_p_m if gear == Gear.NOT_P else controller_params.p_m
    other = Gear.P if gear == Gear.NOT_P else Gear.NOT_P
    pp = plant_params.with_overrides({"initial": {"spring_loaded": True, "cable_position_m": start_m}})
    loop = ClosedLoop(Plant(pp), ActuatorController(controller_params))
    if other == Gear.P:
        loop.run(1.0, until=ready_in(Gear.P))
    else:
        # boot sequence ends in P: bring it to not-P first
        loop.run(1.0, until=ready_in(Gear.P))
        loop.controller.request(Gear.NOT_P, loop.t_s)
        loop.run(1.0, until=ready_in(Gear.NOT_P))
    t0 = loop.t_s
    loop.controller.request(gear, t0)
    loop.run(horizon_s, until=ready_in(gear))
    reached = loop.controller.status.state == State.READY
    loop.run(tail_s)
    tr = loop.trajectory()
    m = tr["t"] > t0
    t, c = np.concatenate([[t0], tr["t"][m]]), np.concatenate([[start_m], tr["cable"][m]])
    settle = settle_time(t, c, target, band_m) if reached else math.inf
    return ShiftMetrics(settle_s=settle, overshoot_frac=overshoot_fraction(c, start_m, target),
                        final_error_m=float(c[-1] - target), reached=reached,
                        peak_current_a=float(np.abs(tr["current"][m]).max()))


def _bang_bang_rest(plant_params: PlantParams, start_m: float, target_m: float, t_switch_s: float,
                    dt_s: float, supply_v: float) -> tuple[float, float]:
    """Full voltage toward the target, full reverse from ``t_switch_s`` until the motor stops:
    (rest position, time of rest)."""
    pp = plant_params.with_overrides({"initial": {"spring_loaded": True, "cable_position_m": start_m}})
    plant = Plant(pp)
    sign = 1.0 if target_m > start_m else -1.0
    t = 0.0
    moved = False
    while t < 1.0:
        v = sign * supply_v if t < t_switch_s else -sign * supply_v
        tr = plant.step(dt_s, v).truth
        t += dt_s
        w = tr.motor_speed_rad_s
        if w * sign > 0:
            moved = True
        if moved and t >= t_switch_s and w * sign <= 0.0:
            return tr.cable_position_m, t
    return plant.truth.cable_position_m, t


def bang_bang_time(plant_params: PlantParams, start_m: float, target_m: float, supply_v: float,
                   dt_s: float = 1e-4, tol_m: float = 1e-6) -> float:
    """Time-optimal shift on the model: the earliest switching instant from which the cable
    still comes to rest at the target (within ``tol_m``; at P the block may stop it), found by
    bisection; returns the time of rest for that instant."""
    def reaches(t_switch):
        pos, t_rest = _bang_bang_rest(plant_params, start_m, target_m, t_switch, dt_s, supply_v)
        gone = pos >= target_m - tol_m if target_m > start_m else pos <= target_m + tol_m
        return gone, t_rest
    lo, hi = 0.0, 0.5
    ok, t_hi = reaches(hi)
    if not ok:
        return math.inf
    while hi - lo > dt_s / 4:
        mid = 0.5 * (lo + hi)
        ok, t_rest = reaches(mid)
        if ok:
            hi, t_hi = mid, t_rest
        else:
            lo = mid
    return t_hi


# ---------------------------------------------------------------------------- tuner
MOTOR_SETS = ("", "presets/motor_filtered_test.yaml")


def _plant_sets(extra_files=()):
    from parkact_common.config import config_path
    return [load_plant_params(files=[*extra_files, *([config_path(f)] if f else [])]) for f in MOTOR_SETS]


#: search box of the tuner, log-uniform: kp V/m, ki V/(m s), kd V s/m, reference speed m/s,
#: acceleration and deceleration m/s^2
TUNE_BOUNDS = ((1e3, 5e5), (10.0, 2e4), (1.0, 400.0), (0.06, 0.25), (1.0, 40.0), (1.0, 40.0))


def tune(condition_gears=(("p_to_not_p", Gear.NOT_P), ("not_p_to_p", Gear.P)), max_iter: int = 120,
         samples: int = 200, seed: int = 1, overshoot_spec: float = 0.015, error_spec_m: float = 40e-6,
         log=print) -> dict:
    """Nelder-Mead over log (kp, ki, kd, reference speed, acceleration, deceleration) per condition,
    on both thesis motor sets (the gains must hold for the R/L uncertainty of thesis 5.1).

    Cost: the worse motor set's settle time over its bang-bang time, plus penalties for
    overshoot above ``overshoot_spec``, final error above ``error_spec_m`` and not arriving.
    """
    from scipy.optimize import minimize
    base = load_controller_params()
    if not base.profile_enabled:
        raise ValueError("the tuner tunes the reference profile too: set profile.enabled true")
    plants = _plant_sets()
    out = {}
    for cond, gear in condition_gears:
        start = base.not_p_m if gear == Gear.P else base.p_m
        target = base.not_p_m if gear == Gear.NOT_P else base.p_m
        bb = [bang_bang_time(p, start, target, base.supply_voltage_v) for p in plants]
        g0 = base.gains[cond]

        def gains_of(x):
            kp, ki, kd, v, a, d = (float(e) for e in np.exp(x))
            return {"kp": kp, "ki": ki, "kd": kd, "max_speed_m_s": v, "max_accel_m_s2": a, "max_decel_m_s2": d}

        def cost(x):
            cp = load_controller_params(overrides={"gains": {cond: gains_of(x)}})
            worst = 0.0
            for p, t_bb in zip(plants, bb):
                m = shift_metrics(p, cp, gear)
                c = (m.settle_s / t_bb if math.isfinite(m.settle_s) else 10.0)
                c += 50.0 * max(0.0, m.overshoot_frac - overshoot_spec)
                c += 2e4 * max(0.0, abs(m.final_error_m) - error_spec_m)
                worst = max(worst, c)
            return worst

        # global stage: seeded log-uniform samples (the cost is rough: stiction, discrete settling)
        rng = np.random.default_rng(seed)
        lo, hi = np.log(np.array(TUNE_BOUNDS)).T
        best_x = np.log([g0.kp, max(g0.ki, 1.0), max(g0.kd, 1e-3), *base.profiles[cond]])
        best_c = cost(best_x)
        for _ in range(samples):
            x = rng.uniform(lo, hi)
            c = cost(x)
            if c < best_c:
                best_x, best_c = x, c
        log(f"tune {cond}: best of {samples} samples costs {best_c:.3f}; polishing")
        x0 = best_x
        simplex = [x0] + [x0 + step for step in np.diag([0.5, 0.7, 0.5, 0.2, 0.3, 0.3])]
        res = minimize(cost, x0, method="Nelder-Mead",
                       options={"maxiter": max_iter, "xatol": 0.01, "fatol": 1e-3, "initial_simplex": simplex})
        g = gains_of(res.x)
        out[cond] = {k: float(f"{v:.4g}") for k, v in g.items()}
        log(f"tune {cond}: {out[cond]}  cost {res.fun:.3f} "
            f"({res.nfev} simulations; bang-bang {', '.join(f'{b * 1e3:.1f}' for b in bb)} ms)")
    return out


def control_report(extra_files=()) -> dict:
    """The figures of ``parkact bench control``, for each motor set."""
    base = load_controller_params()
    rows = {}
    for name, p in zip(("chosen", "filtered_test"), _plant_sets(extra_files)):
        m = shift_metrics(p, base, Gear.NOT_P)
        bb = bang_bang_time(p, base.p_m, base.not_p_m, base.supply_voltage_v)
        sl_t, sl_peak = spring_loading(p, base)
        rows[name] = {"settle_s": m.settle_s, "bangbang_s": bb, "settle_ratio": m.settle_s / bb,
                      "overshoot_frac": m.overshoot_frac, "final_error_m": m.final_error_m,
                      "spring_load_s": sl_t, "spring_load_peak_a": sl_peak}
    return rows
