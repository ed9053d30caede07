"""The operating-range sweep: Monte-Carlo and corner cases on the closed-loop core.

Each sample is one actuator (its parts drawn from ``config/tolerances.yaml``) at one
operating point (supply, ambient temperature, motor set). It runs, on the closed loop of
the plant core and the controller core (:mod:`parkact_sim.closed_loop`):

1. spring loading from power-up (time until the latch holds, peak current, and the motor's
   margin: its stall current at the supply and winding temperature over the current the latch
   needs, :attr:`parkact_plant.plant.Plant.latch_current_a`; below 1 no control loads the spring);
2. P -> not-P and 3. not-P -> P (settle time, overshoot as a fraction of the stroke, final
   error, peak current);
4. from not-P, the supply lost: the emergency return on the spring alone (time from the loss
   until the cable is within ``limits.at_p_m`` of P).

A sample fails when a move is not reached, overshoots or ends beyond the limits, a fault
latches, or the return is slower than ``limits.emergency_return_s``. The evaluation is a
plain function of a plain dict, so a Dask worker on another machine runs it as it is.
"""
from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np

from parkact_common.codes import Gear, State, fault_names
from parkact_common.config import config_path
from parkact_common.params_io import ParameterError, Reader, unflatten

#: a row's metric columns, in order (times s, currents A, errors m, overshoot fraction)
METRICS = ("spring_loading_s", "spring_loading_peak_a", "spring_loading_margin",
           "p_to_not_p_s", "p_to_not_p_overshoot", "p_to_not_p_error_m", "p_to_not_p_peak_a",
           "not_p_to_p_s", "not_p_to_p_overshoot", "not_p_to_p_error_m", "not_p_to_p_peak_a",
           "emergency_return_s", "winding_c")


@dataclass(frozen=True)
class Tolerance:
    dist: str           # normal | uniform
    rel: bool           # relative to the nominal (else absolute)
    width: float        # sigma (normal) or half-width (uniform)


@dataclass(frozen=True)
class SweepSpec:
    supply_v: tuple[float, float]
    ambient_c: tuple[float, float]
    nominal_supply_v: float
    nominal_ambient_c: float
    motor_sets: dict            # name -> preset file ("" = plant.yaml alone)
    tolerances: dict            # dotted plant parameter -> Tolerance
    overshoot_frac: float
    final_error_m: float
    emergency_return_s: float
    at_p_m: float
    settle_band_m: float
    shift_horizon_s: float
    spring_loading_horizon_s: float


def load_spec(path=None) -> SweepSpec:
    """``config/tolerances.yaml`` (or ``path``), validated; ParameterError names the entry."""
    import yaml
    try:
        with open(path or config_path("tolerances.yaml"), encoding="utf-8") as f:
            doc = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as exc:
        raise ParameterError(f"tolerances file: {exc}".splitlines()[0]) from None
    r = Reader(doc if isinstance(doc, dict) else {})
    op = r.sub("operating_range")
    supply, ambient = op.numbers("supply_v", 2), op.numbers("ambient_c", 2)
    if not (0.0 < supply[0] <= supply[1] <= 100.0) or not (-60.0 <= ambient[0] <= ambient[1] <= 150.0):
        raise ParameterError("parameter 'operating_range.supply_v'/'ambient_c': [low, high] within 0-100 V, "
                             "-60-150 degC")
    sets = op.raw("motor_sets")
    if not isinstance(sets, dict) or not sets or not all(isinstance(v, str) for v in sets.values()):
        raise ParameterError("parameter 'operating_range.motor_sets' must map names to preset files")
    tols = {}
    raw_tols = r.raw("tolerances") or {}
    if not isinstance(raw_tols, dict):
        raise ParameterError("parameter 'tolerances' must be a mapping")
    for name, t in raw_tols.items():
        if not isinstance(t, dict) or t.get("dist") not in ("normal", "uniform"):
            raise ParameterError(f"parameter 'tolerances.{name}': dist must be normal or uniform")
        tr = Reader(t, f"tolerances.{name}")
        if t["dist"] == "uniform":
            tols[name] = Tolerance("uniform", True, tr.number("rel", 0.0, 0.9))
        elif "abs_sigma" in t:
            tols[name] = Tolerance("normal", False, tr.number("abs_sigma", 0.0))
        else:
            tols[name] = Tolerance("normal", True, tr.number("rel_sigma", 0.0, 0.3))
    lim = r.sub("limits")
    return SweepSpec(
        supply_v=(supply[0], supply[1]), ambient_c=(ambient[0], ambient[1]),
        nominal_supply_v=op.number("nominal_supply_v", supply[0], supply[1]),
        nominal_ambient_c=op.number("nominal_ambient_c", ambient[0], ambient[1]),
        motor_sets=dict(sets), tolerances=tols,
        overshoot_frac=lim.number("overshoot_frac", 0.0, 1.0), final_error_m=lim.positive("final_error_m"),
        emergency_return_s=lim.positive("emergency_return_s"), at_p_m=lim.positive("at_p_m"),
        settle_band_m=lim.positive("settle_band_m"),
        shift_horizon_s=lim.number("shift_horizon_s", 0.05, 10.0),
        spring_loading_horizon_s=lim.number("spring_loading_horizon_s", 0.05, 10.0))


# ---------------------------------------------------------------------------- the samples
@functools.lru_cache(maxsize=None)
def _nominal(preset: str):
    from parkact_plant.params import load_plant_params
    return load_plant_params([config_path(preset)] if preset else [])


def _get(raw: dict, dotted: str) -> float:
    node = raw
    for k in dotted.split("."):
        if not isinstance(node, dict) or k not in node:
            raise ParameterError(f"parameter 'tolerances.{dotted}' names no plant parameter")
        node = node[k]
    return float(node)


def _draw(rng: np.random.Generator, nominal: float, tol: Tolerance) -> float:
    if tol.dist == "uniform":
        return nominal * rng.uniform(1.0 - tol.width, 1.0 + tol.width)
    z = float(np.clip(rng.standard_normal(), -3.0, 3.0))
    return nominal * (1.0 + tol.width * z) if tol.rel else nominal + tol.width * z


def monte_carlo(spec: SweepSpec, n: int, seed: int = 0) -> list[dict]:
    """``n`` samples: the operating point uniform over the range, a motor set at random, each
    toleranced parameter drawn from its distribution (values absolute, ready to override)."""
    rng = np.random.default_rng(seed)
    names = sorted(spec.motor_sets)
    out = []
    for k in range(n):
        motor_set = names[int(rng.integers(len(names)))]
        raw = _nominal(spec.motor_sets[motor_set]).raw
        out.append({"sample": k, "kind": "monte_carlo", "motor_set": motor_set,
                    "supply_v": float(rng.uniform(*spec.supply_v)), "ambient_c": float(rng.uniform(*spec.ambient_c)),
                    "parts": {name: _draw(rng, _get(raw, name), t) for name, t in sorted(spec.tolerances.items())}})
    return out


def corners(spec: SweepSpec, start: int = 0) -> list[dict]:
    """Every end of the supply and temperature range with each motor set, and each set's
    nominal point; the parts at their nominal values."""
    out = []
    for motor_set in sorted(spec.motor_sets):
        points = [(spec.nominal_supply_v, spec.nominal_ambient_c)] + list(itertools.product(spec.supply_v, spec.ambient_c))
        for supply_v, ambient_c in points:
            out.append({"sample": start + len(out), "kind": "corner", "motor_set": motor_set,
                        "supply_v": supply_v, "ambient_c": ambient_c, "parts": {}})
    return out


# ---------------------------------------------------------------------------- one sample
def beyond_the_motor(row: dict) -> bool:
    """A row whose motor cannot hold the latch: its stall current below the latch's need."""
    return row["spring_loading_margin"] < 1.0


def evaluate(sample: dict, spec: SweepSpec) -> dict:
    """Run one sample (see the module doc); a row of :data:`METRICS` plus ``failures``."""
    from parkact_controller.actuator import ActuatorController
    from parkact_plant.plant import Fault, Plant

    from .closed_loop import ClosedLoop, ready_in
    from .metrics import overshoot_fraction, settle_time

    row = {k: sample[k] for k in ("sample", "kind", "motor_set", "supply_v", "ambient_c")}
    row.update({k: math.nan for k in METRICS})
    row.update(sample["parts"])
    failures: list[str] = []
    overrides = unflatten(sample["parts"])
    overrides.setdefault("thermal", {})["ambient_c"] = sample["ambient_c"]
    try:
        pp = _nominal(spec.motor_sets[sample["motor_set"]]).with_overrides(overrides)
    except ParameterError as exc:
        row["failures"] = f"parameters refused: {exc}"
        return row
    cp = _controller_params()
    plant = Plant(pp)
    plant.set_supply(sample["supply_v"])
    loop = ClosedLoop(plant, ActuatorController(cp))
    ctl = loop.controller

    def faulted(what: str) -> bool:
        st = ctl.status
        if st.state in (State.FAULT, State.EMERGENCY):
            failures.append(f"{what}: {st.message} ({fault_names(int(st.faults))})")
            return True
        return False

    # 1. spring loading; what the motor can give at the latch against what it needs there, so
    # a failure the physics makes is told from one the controller makes
    stall_a, need_a = sample["supply_v"] / plant.armature[0], plant.latch_current_a
    row["spring_loading_margin"] = stall_a / need_a
    beyond = (f" (beyond the motor: its stall current {stall_a:.1f} A is below the {need_a:.1f} A the latch needs)"
              if beyond_the_motor(row) else "")
    tr = loop.run(spec.spring_loading_horizon_s, until=ready_in(Gear.P))
    row["spring_loading_peak_a"] = float(np.abs(tr["current"]).max()) if len(tr) else math.nan
    n_failures = len(failures)
    if not faulted("spring loading"):
        if ready_in(Gear.P)(loop):
            row["spring_loading_s"] = loop.t_s
        else:
            failures.append(f"spring loading: not latched in {spec.spring_loading_horizon_s:g} s")
    if len(failures) > n_failures:
        failures[-1] += beyond
    # 2., 3. the two shifts
    moves = (("p_to_not_p", Gear.NOT_P, cp.p_m, cp.not_p_m), ("not_p_to_p", Gear.P, cp.not_p_m, cp.p_m))
    stroke_m = abs(cp.not_p_m - cp.p_m)
    stopped = bool(failures)          # a fault or a move not reached ends the sample's run
    for name, gear, start_m, target_m in moves:
        if stopped:
            break
        t0 = loop.t_s
        n0 = len(loop._rows)
        ctl.request(gear, t0)
        loop.run(spec.shift_horizon_s, until=ready_in(gear))
        reached = ready_in(gear)(loop)
        loop.run(0.05)        # the tail: an overshoot after READY, the rest position
        tr = loop.trajectory()
        t = np.concatenate([[t0], tr["t"][n0:]])
        c = np.concatenate([[start_m], tr["cable"][n0:]])
        row[f"{name}_overshoot"] = overshoot_fraction(c, start_m, target_m) * abs(target_m - start_m) / stroke_m
        row[f"{name}_error_m"] = float(c[-1] - target_m)
        row[f"{name}_peak_a"] = float(np.abs(tr["current"][n0:]).max())
        if faulted(name):
            stopped = True
        elif not reached:
            failures.append(f"{name}: not READY in {gear.name} within {spec.shift_horizon_s:g} s")
            stopped = True
        else:
            row[f"{name}_s"] = settle_time(t, c, target_m, spec.settle_band_m)
            if row[f"{name}_overshoot"] > spec.overshoot_frac:
                failures.append(f"{name}: overshoot {row[f'{name}_overshoot'] * 100:.1f} % of the stroke")
            if abs(row[f"{name}_error_m"]) > spec.final_error_m:
                failures.append(f"{name}: final error {row[f'{name}_error_m'] * 1e6:.0f} um")
    # 4. the emergency return from not-P
    if not stopped:
        ctl.request(Gear.NOT_P, loop.t_s)
        loop.run(spec.shift_horizon_s, until=ready_in(Gear.NOT_P))
        if ready_in(Gear.NOT_P)(loop):
            t_loss = loop.t_s
            plant.inject(Fault.POWER_LOSS)
            loop.run(2.0 * spec.emergency_return_s + 0.5,
                     until=lambda lp: lp.plant.truth.cable_position_m - cp.p_m <= spec.at_p_m)
            back = loop.plant.truth.cable_position_m - cp.p_m <= spec.at_p_m
            row["emergency_return_s"] = loop.t_s - t_loss if back else math.inf
            if not back:
                failures.append("emergency return: the cable never reached P")
            elif row["emergency_return_s"] > spec.emergency_return_s:
                failures.append(f"emergency return: {row['emergency_return_s']:.3f} s, slower than "
                                f"{spec.emergency_return_s:g} s")
        else:
            faulted("not-P before the supply loss") or failures.append("not-P before the supply loss: not reached")
    row["winding_c"] = plant.winding.temperature_c
    row["failures"] = "; ".join(failures)
    return row


@functools.lru_cache(maxsize=1)
def _controller_params():
    from parkact_controller.params import load_controller_params
    return load_controller_params()


def evaluate_batch(samples: list[dict], spec: SweepSpec) -> list[dict]:
    """One Dask task: several samples (a task costs the scheduler ~1 ms; a sample ~0.3 s)."""
    return [evaluate(s, spec) for s in samples]


# ---------------------------------------------------------------------------- the run
def run(samples: list[dict], spec: SweepSpec, client=None, batch: int = 4, progress=None) -> list[dict]:
    """Evaluate ``samples``: on ``client`` (a ``dask.distributed.Client``) in batches, or here.

    ``progress(done, total)`` is called as results come in. Rows come back in sample order.
    """
    total = len(samples)
    rows: list[dict] = []
    if client is None:
        for s in samples:
            rows.append(evaluate(s, spec))
            if progress:
                progress(len(rows), total)
        return rows
    from dask.distributed import as_completed
    chunks = [samples[k:k + batch] for k in range(0, total, batch)]
    futures = client.map(evaluate_batch, chunks, spec=spec, pure=False)
    for fut in as_completed(futures):
        rows.extend(fut.result())
        if progress:
            progress(len(rows), total)
    return sorted(rows, key=lambda r: r["sample"])


def summarize(rows: list[dict], spec: SweepSpec) -> dict:
    """Percentiles (5, 50, 95, 99, max) of every metric over the rows that have it, the
    failures, and the worst sample of each time with what made it."""
    out: dict = {"samples": len(rows), "failed": sum(1 for r in rows if r["failures"]), "metrics": {}, "worst": {}}
    for m in METRICS:
        v = np.array([r[m] for r in rows], dtype=float)
        v = v[np.isfinite(v)]
        if not len(v):
            continue
        key = np.abs(v) if m.endswith("_error_m") else -v if m.endswith("_margin") else v
        out["metrics"][m] = {"p5": float(np.percentile(v, 5)), "p50": float(np.percentile(v, 50)),
                             "p95": float(np.percentile(v, 95)), "p99": float(np.percentile(v, 99)),
                             "max": float(v[np.argmax(key)]), "n": int(len(v))}
    for m in ("spring_loading_s", "p_to_not_p_s", "not_p_to_p_s", "emergency_return_s"):
        ok = [r for r in rows if math.isfinite(r[m])]
        if ok:
            w = max(ok, key=lambda r: r[m])
            out["worst"][m] = {k: w[k] for k in ("sample", "kind", "motor_set", "supply_v", "ambient_c", m)} | {
                "parts": {k: w[k] for k in sorted(spec.tolerances) if k in w}}
    out["failures"] = [{k: r[k] for k in ("sample", "kind", "motor_set", "supply_v", "ambient_c", "failures")}
                       for r in rows if r["failures"]]
    out["failed_beyond_motor"] = sum(1 for r in rows if r["failures"] and beyond_the_motor(r))
    return out
