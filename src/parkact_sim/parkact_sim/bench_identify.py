"""``parkact bench identify``: identification of a 4 s identify-scenario recording made by the
simulation with parameters the benchmark keeps to itself (no ROS here).

``--cases N`` adds the study of issue 15's validation: N hidden plants drawn at random (seeded,
``study`` in ``config/identify.yaml``), each recorded and identified with the shipped fit; per
parameter, how many cases report it identified, within its tolerance, and with the true value
inside the reported 95 % interval (the issue asks 9 of 10).

Figures: ``identify_s`` (one core) beside its yardstick ``model_run_s`` (one replay of the
recording through the model, timed in the same run) and the ``model_runs`` the fit took;
``max_rel_error`` over the parameters the fit reports identified; ``validate_nrmse_position``
and ``validate_nrmse_current`` of the identified model against the recording.
"""
from __future__ import annotations

import json
import time

from parkact_common.params_io import deep_merge

#: the hidden plant: base values times these
FACTORS = {"R": 1.2, "kt": 0.95, "J": 0.9, "F0": 1.1, "friction_dynamic": 1.25}


def recording(factors: dict | None = None, seed: int = 21, events=None, duration_s: float | None = None,
              extra: dict | None = None):
    """A recording of the identify scenario (or ``events`` for ``duration_s``) by a plant whose
    parameters are the base ones times ``factors`` (default :data:`FACTORS`), ``extra`` merged
    over them; returns (run, the true raw parameters)."""
    from parkact_controller.actuator import ActuatorController
    from parkact_controller.params import load_controller_params
    from parkact_plant.params import parse_plant_params
    from parkact_plant.plant import Plant

    from . import identify as idf
    from .closed_loop import ClosedLoop
    from .run_data import from_trajectory
    from .scenario import load_scenario
    base = idf.base_params()
    over = {}
    for name, f in (FACTORS if factors is None else factors).items():
        idf._set(over, idf.PARAMETERS[name][0], idf._get(base, idf.PARAMETERS[name][0]) * f)
    raw = deep_merge(deep_merge(base, over), extra or {})
    raw["seed"] = seed
    sc = load_scenario("identify")
    # (the scenario's own controller settings, as parkact sim applies them; the recording's
    # controller tolerates the longer spring loading of a slower motor: it is the plant that is
    # being measured here, not the supervisor)
    ctl = ActuatorController(load_controller_params(overrides=deep_merge(sc.controller, {"supervisor": {"overcurrent_time_s": 0.4}})))
    tr = ClosedLoop(Plant(parse_plant_params(raw)), ctl).run(duration_s or sc.duration_s, events or sc.events)
    return from_trajectory(tr, ctl.p.control_period_s, f"simulated identify scenario, seed {seed}"), raw


def study(cases: int, seed: int = 100) -> dict:
    """The ``--cases`` study (see the module's doc): per parameter ``[identified, within
    tolerance, true value inside the 95 % interval]`` over ``cases``, and each case's errors."""
    import random

    from . import identify as idf
    cfg = idf.load_settings()["study"]
    counts = {name: [0, 0, 0] for name in cfg["tolerance"]}
    rows = []
    for case in range(cases):
        rng = random.Random(seed + case)
        factors = {name: rng.uniform(lo, hi) for name, (lo, hi) in cfg["factors"].items()}
        run, raw = recording(seed=seed + 1000 + case, factors=factors)
        res = idf.identify([run], idf.base_params())
        row = {}
        for e in res.estimates:
            if e.name not in counts:
                continue
            true = idf._get(raw, e.path)
            err = e.value / true - 1.0
            inside = e.ci95 is not None and e.ci95[0] <= true <= e.ci95[1]
            c = counts[e.name]
            c[0] += e.identified
            c[1] += e.identified and abs(err) <= cfg["tolerance"][e.name]
            c[2] += e.identified and inside
            row[e.name] = err if e.identified else None
        rows.append(row)
    return {"cases": cases, "counts": counts, "errors": rows}


def bench_identify(as_json: bool, cases: int = 0) -> int:
    from . import identify as idf
    from .validate import validate
    run, raw = recording()
    base = idf.base_params()
    model = idf.Model(run, base, idf.load_settings())
    model.simulate({})                                   # compiled
    t0 = time.perf_counter()
    for _ in range(5):
        model.simulate({})
    model_run_s = (time.perf_counter() - t0) / 5
    res = idf.identify([run], base)
    errors = {e.name: abs(e.value / idf._get(raw, e.path) - 1.0) for e in res.estimates
              if e.identified and idf._get(raw, e.path) != 0}
    v = validate(run, idf.merged_preset([], res))
    figures = {"recording_s": float(len(run) * run.period_s), "identify_s": res.seconds, "model_run_s": model_run_s,
               "model_runs": res.evaluations, "identified": sorted(errors), "rel_error": errors,
               "max_rel_error": max(errors.values()) if errors else None,
               "unidentified": [e.name for e in res.estimates if not e.identified],
               "validate_nrmse_position": v["nrmse"]["position"], "validate_nrmse_current": v["nrmse"]["current"]}
    st = study(cases) if cases else None
    if st:
        figures["study"] = st
    if as_json:
        print(json.dumps(figures))
        return 0
    print(f"identify: {figures['recording_s']:.1f} s recording of the identify scenario, hidden plant {FACTORS}")
    print(f"  {res.seconds:.1f} s on one core: {res.evaluations} model runs of {model_run_s * 1e3:.1f} ms each "
          f"(yardstick: {res.evaluations * model_run_s:.1f} s of model runs)")
    print("  identified: " + ", ".join(f"{k} {v * 100:.1f} %" for k, v in sorted(errors.items(), key=lambda kv: -kv[1])))
    print(f"  unidentified: {', '.join(figures['unidentified']) or 'none'}")
    print(f"  validation after: position NRMSE {v['nrmse']['position'] * 100:.2f} %, current {v['nrmse']['current'] * 100:.2f} %")
    if st:
        print(f"study of {cases} hidden plants (config/identify.yaml study): identified / within tolerance / "
              f"true value inside the 95 % interval")
        for name, (n_id, n_ok, n_in) in st["counts"].items():
            print(f"  {name:22s} {n_id:3d} {n_ok:3d} {n_in:3d}   of {cases}")
    return 0
