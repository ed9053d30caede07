"""``parkact bench plant``: real-time factors of the plant core and the solve_ivp yardstick.

The cycle: spring loading at -12 V, a pause, P -> not-P at +12 V, braking at 0 V, back toward
P at -12 V, braking: one voltage per 1 ms period, open loop, the same schedule for every
integrator. Timed side by side in one run (machines here are noisy): the kernel in averaged
and in switching mode (``bridge.switching_substeps_per_period`` steps per PWM period), and
``scipy.integrate.solve_ivp`` (LSODA, rtol 1e-6) on the same averaged model
(:mod:`parkact_plant.reference`), with the largest cable-position deviation between the two.
"""
from __future__ import annotations

import json
import time

import numpy as np

from parkact_plant.params import load_plant_params
from parkact_plant.plant import Plant
from parkact_plant.reference import ReferenceModel

PERIOD_S = 1e-3
CYCLE = ((-12.0, 0.17), (0.0, 0.05), (12.0, 0.09), (0.0, 0.10), (-12.0, 0.09), (0.0, 0.10))


def missing_periods(stamps_s, period_s: float) -> int:
    """Periods absent from a stream that should have one sample each (from the stamp gaps)."""
    stamps = np.unique(np.asarray(stamps_s, dtype=float))
    return int(np.sum(np.maximum(np.round(np.diff(stamps) / period_s) - 1, 0))) if len(stamps) > 1 else 0


def schedule() -> np.ndarray:
    return np.concatenate([np.full(int(round(d / PERIOD_S)), v) for v, d in CYCLE])


def _time_kernel(params, mode, volts, repeats):
    Plant(params, pwm_mode=mode).run_schedule(PERIOD_S, volts[:5])      # compile / load the cache
    best = float("inf")
    for _ in range(repeats):
        plant = Plant(params, pwm_mode=mode)
        t0 = time.perf_counter()
        out = plant.run_schedule(PERIOD_S, volts)
        best = min(best, time.perf_counter() - t0)
    return best, out


def bench_plant(as_json: bool, repeats: int = 20) -> int:
    params = load_plant_params()
    volts = schedule()
    sim_s = len(volts) * PERIOD_S
    t_avg, out_avg = _time_kernel(params, "averaged", volts, repeats)
    t_sw, out_sw = _time_kernel(params, "switching", volts, repeats)
    ref = ReferenceModel(params)
    t0 = time.perf_counter()
    out_ref = ref.simulate(volts, PERIOD_S)
    t_ivp = time.perf_counter() - t0
    dev = float(np.abs(out_avg[:, 1] - out_ref[:, 1]).max())
    dev_sw = float(np.abs(out_sw[:, 1] - out_ref[:, 1]).max())
    figures = {"averaged_rtf": sim_s / t_avg, "switching_rtf": sim_s / t_sw, "solve_ivp_speedup": t_ivp / t_avg,
               "max_position_deviation_m": dev}
    if as_json:
        print(json.dumps(figures))
        return 0
    print(f"plant cycle: spring loading, P -> not-P, back toward P; {sim_s:.2f} s simulated, best of {repeats}")
    print(f"  averaged  ({Plant(params, 'averaged').substep_s * 1e6:.0f} us substeps): {t_avg * 1e3:8.2f} ms wall, "
          f"{figures['averaged_rtf']:8.0f}x real time")
    print(f"  switching ({params.bridge.switching_substeps_per_period} steps / PWM period): {t_sw * 1e3:8.2f} ms wall, "
          f"{figures['switching_rtf']:8.0f}x real time")
    print(f"  solve_ivp LSODA rtol 1e-6 (same averaged model): {t_ivp * 1e3:8.1f} ms wall ({ref.nfev} evaluations); "
          f"averaged kernel {figures['solve_ivp_speedup']:.0f}x faster")
    print(f"  max cable deviation vs solve_ivp: averaged {dev * 1e6:.2f} um, switching {dev_sw * 1e6:.2f} um; "
          f"final cable {out_avg[-1, 1] * 1e3:.3f} / {out_ref[-1, 1] * 1e3:.3f} mm, latched at "
          f"{out_avg[np.argmax(out_avg[:, 2] <= 1e-9), 0] * 1e3:.0f} ms")
    return 0

