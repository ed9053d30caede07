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
                  band_m: float = 0.1e-3, horizon_s: float = 0.6, tail_s: float = 0.1,
                  supply_v: float | None = None) -> ShiftMetrics:
    """Start latched in the other gear, ask for ``gear``, measure (see the module doc); the
    plant on ``supply_v`` (V) when given, else on its nominal supply."""
    start_m = controller_params.p_m if gear == Gear.NOT_P else controller_params.not_p_m
    target = controller_params.not_p_m if gear == Gear.NOT_P else controller_params.p_m
    other = Gear.P if gear == Gear.NOT_P else Gear.NOT_P
    pp = plant_params.with_overrides({"initial": {"spring_loaded": True, "cable_position_m": start_m}})
    plant = Plant(pp)
    if supply_v is not None:
        plant.set_supply(supply_v)
    loop = ClosedLoop(plant, ActuatorController(controller_params))
    if other == Gear.P:
        loop.run(1.0, until=ready_in(Gear.P))
    else:
        # boot sequence ends in P: bring it to not-P first
        loop.run(1.0, until=ready_in(Gear.P))
        loop.controller.request(Gear.NOT_P, loop.t_s)
        loop.run(1.0, until=ready_in(Gear.NOT_P))
    t0, n0 = loop.t_s, len(loop._rows)
    loop.controller.request(gear, t0)
    loop.run(horizon_s, until=ready_in(gear))
    reached = loop.controller.status.state == State.READY
    loop.run(tail_s)
    return _measured(loop, t0, n0, start_m, target, reached, band_m)


def _measured(loop: ClosedLoop, t0: float, n0: int, start_m: float, target_m: float, reached: bool,
              band_m: float) -> ShiftMetrics:
    """The figures of a move asked for at ``t0`` (the loop's rows from ``n0`` on) from
    ``start_m`` to ``target_m``; see the module doc."""
    tr = loop.trajectory()
    t, c = np.concatenate([[t0], tr["t"][n0:]]), np.concatenate([[start_m], tr["cable"][n0:]])
    return ShiftMetrics(settle_s=settle_time(t, c, target_m, band_m) if reached else math.inf,
                        overshoot_frac=overshoot_fraction(c, start_m, target_m), final_error_m=float(c[-1] - target_m),
                        reached=reached, peak_current_a=float(np.abs(tr["current"][n0:]).max()))


def _bang_bang_rest(plant_params: PlantParams, start_m: float, target_m: float, t_switch_s: float,
                    dt_s: float, supply_v: float, current_limit_a: float | None = None) -> tuple[float, float, float]:
    """Full voltage toward the target, full reverse from ``t_switch_s`` until the motor stops:
    (rest position, time of rest, peak armature current). With ``current_limit_a`` the voltage is held where the
    armature's quasi-static current ``(V - kt w) / R`` is that limit (the model's own R and kt)."""
    pp = plant_params.with_overrides({"initial": {"spring_loaded": True, "cable_position_m": start_m}})
    plant = Plant(pp)
    plant.set_supply(supply_v)
    sign = 1.0 if target_m > start_m else -1.0
    t = 0.0
    moved = False
    w = peak_a = 0.0
    while t < 1.0:
        v = sign * supply_v if t < t_switch_s else -sign * supply_v
        if current_limit_a is not None:
            r_ohm, kt = plant.armature
            emf = kt * w
            v = min(max(v, emf - r_ohm * current_limit_a), emf + r_ohm * current_limit_a)
        tr = plant.step(dt_s, v).truth
        t += dt_s
        w = tr.motor_speed_rad_s
        peak_a = max(peak_a, abs(tr.motor_current_a))
        if w * sign > 0:
            moved = True
        if moved and t >= t_switch_s and w * sign <= 0.0:
            return tr.cable_position_m, t, peak_a
    return plant.truth.cable_position_m, t, peak_a


def bang_bang_time(plant_params: PlantParams, start_m: float, target_m: float, supply_v: float,
                   dt_s: float = 1e-4, tol_m: float = 1e-6, current_limit_a: float | None = None) -> float:
    """Time-optimal shift on the model: the earliest switching instant from which the cable
    still comes to rest at the target (within ``tol_m``; at P the block may stop it), found by
    bisection; returns the time of rest for that instant. ``current_limit_a``: the same within
    that armature current (the controller's limit: what the actuator may really do)."""
    def reaches(t_switch):
        pos, t_rest, _ = _bang_bang_rest(plant_params, start_m, target_m, t_switch, dt_s, supply_v, current_limit_a)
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


class MoveRig:
    """A closed loop brought once to rest in ``start`` (booted, spring loaded, READY), copied for
    each trial of a move from there: the tuner's trials of one move class differ only in that
    class's gains and reference, and the way to ``start`` is never a move of the class tuned
    (out of P it starts in P; into P and between gears it gets there out of P)."""

    def __init__(self, plant_params: PlantParams, controller_params: ControllerParams, start: Gear,
                 supply_v: float | None = None):
        cp = controller_params
        pp = plant_params.with_overrides({"initial": {"spring_loaded": True, "cable_position_m": cp.p_m}})
        plant = Plant(pp)
        if supply_v is not None:
            plant.set_supply(supply_v)
        loop = ClosedLoop(plant, ActuatorController(cp))
        loop.run(1.0, until=ready_in(Gear.P))
        if start != Gear.P:
            loop.controller.request(start, loop.t_s)
            loop.run(1.0, until=ready_in(start))
        if not ready_in(start)(loop):
            raise RuntimeError(f"the loop does not come to rest in {start.name}: {loop.controller.status.message}")
        loop._rows = loop._rows[-1:]                 # the copies carry no history
        self.start, self.plant_params, self.supply_v = start, plant_params, supply_v
        self._loop = loop

    def run(self, controller_params: ControllerParams, gear: Gear, band_m: float = 0.1e-3,
            horizon_s: float = 0.6, tail_s: float = 0.05) -> ShiftMetrics:
        """The move to ``gear`` with ``controller_params`` (see the module doc for the figures)."""
        import copy
        loop = copy.deepcopy(self._loop)
        loop.controller.retune(controller_params)
        cp = controller_params
        s_m, t_m = cp.gear_positions_m[self.start], cp.gear_positions_m[gear]
        t0, n0 = loop.t_s, len(loop._rows)
        loop.controller.request(gear, t0)
        loop.run(horizon_s, until=ready_in(gear))
        reached = ready_in(gear)(loop)
        loop.run(tail_s)
        return _measured(loop, t0, n0, s_m, t_m, reached, band_m)


def move_classes(controller_params: ControllerParams) -> dict[str, list[tuple[Gear, Gear]]]:
    """The moves of each move class the configured gears have (see
    :func:`parkact_controller.actuator.move_class`): out of P to every gear, from every gear
    into P, and between every two gears other than P (none on the P/not-P gearbox)."""
    from parkact_controller.actuator import move_class
    gears = controller_params.gears
    out: dict[str, list[tuple[Gear, Gear]]] = {}
    for a in gears:
        for b in gears:
            if a != b:
                out.setdefault(move_class(a, b), []).append((a, b))
    return out


# ---------------------------------------------------------------------------- tuner
MOTOR_SETS = ("", "presets/motor_filtered_test.yaml")


def _plant_sets(extra_files=()):
    from parkact_common.config import config_path
    return [load_plant_params(files=[*extra_files, *([config_path(f)] if f else [])]) for f in MOTOR_SETS]


@dataclass(frozen=True)
class Corner:
    """One operating point of the tuner and the corner report: a motor set at a supply and an
    ambient temperature (``config/tolerances.yaml``'s range; its nominal point included)."""

    motor_set: str
    supply_v: float
    ambient_c: float
    plant: PlantParams
    nominal: bool

    @property
    def label(self) -> str:
        return f"{self.motor_set} {self.supply_v:g} V {self.ambient_c:g} degC"


def corners(extra_files=()) -> list[Corner]:
    """Each motor set at its nominal point and at every end of supply x temperature."""
    import itertools

    from parkact_common.config import config_path

    from .sweep import load_spec
    spec = load_spec()
    out = []
    for name, preset in sorted(spec.motor_sets.items()):
        points = [(spec.nominal_supply_v, spec.nominal_ambient_c, True)] + [
            (v, t, False) for v, t in itertools.product(spec.supply_v, spec.ambient_c)]
        for supply_v, ambient_c, nominal in points:
            p = load_plant_params(files=[*extra_files, *([config_path(preset)] if preset else [])],
                                  overrides={"thermal": {"ambient_c": ambient_c}})
            out.append(Corner(name, supply_v, ambient_c, p, nominal))
    return out


def corner_report(controller_params: ControllerParams | None = None) -> list[dict]:
    """The shipped (or given) gains at every corner: each move class's settle time against the
    bang-bang time on the same plant and supply, overshoot and final error."""
    cp = controller_params or load_controller_params()
    rows = []
    for c in corners():
        for cond, gear, start, target in (("p_to_not_p", Gear.NOT_P, cp.p_m, cp.not_p_m),
                                          ("not_p_to_p", Gear.P, cp.not_p_m, cp.p_m)):
            m = shift_metrics(c.plant, cp, gear, supply_v=c.supply_v)
            bb = bang_bang_time(c.plant, start, target, c.supply_v)
            bb_lim = bang_bang_time(c.plant, start, target, c.supply_v, current_limit_a=cp.current_limit_a)
            rows.append({"corner": c.label, "nominal": c.nominal, "motor_set": c.motor_set, "supply_v": c.supply_v,
                         "ambient_c": c.ambient_c, "move": cond, "settle_s": m.settle_s, "bangbang_s": bb,
                         "settle_ratio": m.settle_s / bb, "bangbang_limited_s": bb_lim,
                         "settle_ratio_limited": m.settle_s / bb_lim, "overshoot_frac": m.overshoot_frac,
                         "final_error_m": m.final_error_m, "reached": m.reached})
    return rows


#: search box of the tuner, log-uniform: kp V/m, ki V/(m s), kd V s/m, reference speed m/s,
#: acceleration and deceleration m/s^2
TUNE_BOUNDS = ((1e3, 5e5), (10.0, 2e4), (1.0, 400.0), (0.06, 0.25), (1.0, 40.0), (1.0, 40.0))


def tune(classes=None, max_iter: int = 120, samples: int = 200, seed: int = 1, overshoot_spec: float = 0.015,
         error_spec_m: float = 40e-6, log=print, at_corners: bool = False, extra_files=()) -> dict:
    """Nelder-Mead over log (kp, ki, kd, reference speed, acceleration, deceleration) per move
    class (:func:`move_classes` of the configuration with ``extra_files``, e.g. the P/R/N/D
    preset; ``classes`` picks some), each on all of the class's moves, on both thesis motor
    sets (the gains must hold for the R/L uncertainty of thesis 5.1), and with ``at_corners``
    at every corner of supply x temperature too (:func:`corners`).

    Cost: the worst move's settle time over its bang-bang time on the same plant, plus
    penalties for overshoot above ``overshoot_spec`` of the move's own stroke, final error
    above ``error_spec_m`` and not arriving.
    """
    from scipy.optimize import minimize
    base = load_controller_params(files=list(extra_files))
    if not base.profile_enabled:
        raise ValueError("the tuner tunes the reference profile too: set profile.enabled true")
    if at_corners:
        points = [(c.plant, c.supply_v) for c in corners(extra_files)]
    else:
        points = [(p, base.supply_voltage_v) for p in _plant_sets(extra_files)]
    all_classes = move_classes(base)
    unknown = set(classes or ()) - set(all_classes)
    if unknown:
        raise ValueError(f"no move class {', '.join(sorted(unknown))} in this configuration "
                         f"(it has {', '.join(all_classes)})")
    curve = {c for c in all_classes if base.laws[c] != "pid"}
    if classes and set(classes) & curve:
        raise ValueError(f"move class {', '.join(sorted(set(classes) & curve))} runs the braking curve (laws), "
                         f"which has no PID gains or reference to tune: set laws.<class> to pid to tune one")
    out = {}
    for cond, moves in all_classes.items():
        if classes and cond not in classes:
            continue
        if cond in curve:
            log(f"tune {cond}: skipped, it runs the braking curve (laws.{cond}: {base.laws[cond]})")
            continue
        # each move from rest in its start gear, once per plant; the trials copy it
        trials = []
        for p, v in points:
            rigs: dict[Gear, MoveRig] = {}
            for start, gear in moves:
                if start not in rigs:                 # (one boot per start gear, not per move)
                    rigs[start] = MoveRig(p, base, start, v)
                rig = rigs[start]
                trials.append((rig, gear, bang_bang_time(p, base.gear_positions_m[start],
                                                         base.gear_positions_m[gear], v)))
        g0 = base.gains[cond]

        def gains_of(x):
            kp, ki, kd, v, a, d = (float(e) for e in np.exp(x))
            return {"kp": kp, "ki": ki, "kd": kd, "max_speed_m_s": v, "max_accel_m_s2": a, "max_decel_m_s2": d}

        def cost(x):
            cp = load_controller_params(files=list(extra_files), overrides={"gains": {cond: gains_of(x)}})
            costs = []
            for rig, gear, t_bb in trials:
                m = rig.run(cp, gear)
                c = (m.settle_s / t_bb if math.isfinite(m.settle_s) else 10.0)
                c += 50.0 * max(0.0, m.overshoot_frac - overshoot_spec)
                c += 2e4 * max(0.0, abs(m.final_error_m) - error_spec_m)
                costs.append(c)
            # at the corners one plant may not be able to arrive at all (a hot, weak motor): the
            # mean keeps a slope where the worst alone is flat
            return max(costs) + (float(np.mean(costs)) if at_corners else 0.0)

        # global stage: seeded log-uniform samples (the cost is rough: stiction, discrete settling)
        rng = np.random.default_rng(seed)
        lo, hi = np.log(np.array(TUNE_BOUNDS)).T
        best_x = np.log([g0.kp, max(g0.ki, 1.0), max(g0.kd, 1e-3), *base.profiles[cond]])
        best_c = cost(best_x)
        log(f"tune {cond} ({len(moves)} moves x {len(points)} plants): the present gains cost {best_c:.3f}")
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
            f"({res.nfev} simulations; bang-bang {', '.join(f'{t[2] * 1e3:.1f}' for t in trials)} ms)")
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


def corner_summary(as_json: bool) -> int:
    """``parkact bench control --corners``: :func:`corner_report` against the issue's targets
    (settle <= 1.25 x bang-bang at every corner, <= 1.15 x at nominal; overshoot <= 2 %, final
    error <= 50 um everywhere). The bang-bang time on the same plant and supply is each row's
    yardstick; beside it the same within the controller's current limit (``bangbang_limited_s``:
    the fastest the actuator may really be, which at 16 V draws far beyond the limit unlimited)."""
    import json
    cp = load_controller_params()
    cp_limit = cp.current_limit_a
    rows = corner_report(cp)
    finite = [r["settle_ratio"] for r in rows if math.isfinite(r["settle_ratio"])]
    f = {"rows": rows,
         "worst_corner_ratio": max((r["settle_ratio"] for r in rows), default=math.nan),
         "worst_nominal_ratio": max((r["settle_ratio"] for r in rows if r["nominal"]), default=math.nan),
         "worst_corner_ratio_limited": max((r["settle_ratio_limited"] for r in rows), default=math.nan),
         "worst_bangbang_limited_ratio": max((r["bangbang_limited_s"] / r["bangbang_s"] for r in rows), default=math.nan),
         "max_overshoot_frac": max(r["overshoot_frac"] for r in rows),
         "max_abs_final_error_m": max(abs(r["final_error_m"]) for r in rows),
         "not_reached": [f"{r['corner']} {r['move']}" for r in rows if not r["reached"] or not math.isfinite(r["settle_s"])],
         "corners_meeting_targets": sum(1 for r in rows if r["settle_ratio"] <= (1.15 if r["nominal"] else 1.25)
                                        and r["overshoot_frac"] <= 0.02 and abs(r["final_error_m"]) <= 50e-6),
         "rows_total": len(rows), "median_ratio": float(np.median(finite)) if finite else math.nan}
    if as_json:
        print(json.dumps(f, default=float))
        return 0
    for r in rows:
        print(f"  {r['corner']:30s} {r['move']:11s} settle {r['settle_s'] * 1e3:6.1f} ms  bang-bang "
              f"{r['bangbang_s'] * 1e3:6.1f} ms  ratio {r['settle_ratio']:5.2f}  (within {cp_limit:g} A "
              f"{r['bangbang_limited_s'] * 1e3:6.1f} ms: {r['settle_ratio_limited']:5.2f})  overshoot "
              f"{r['overshoot_frac'] * 100:5.2f} %  final error {r['final_error_m'] * 1e6:+7.0f} um")
    print(f"worst ratio {f['worst_corner_ratio']:.2f} at the corners (target 1.25), {f['worst_nominal_ratio']:.2f} at nominal "
          f"(target 1.15); {f['corners_meeting_targets']} of {f['rows_total']} rows meet every target; not reached: "
          f"{', '.join(f['not_reached']) or 'none'}")
    print(f"the time-optimal within the {cp_limit:g} A current limit is up to {f['worst_bangbang_limited_ratio']:.2f} x "
          f"the unlimited one; against it the worst ratio is {f['worst_corner_ratio_limited']:.2f}")
    return 0


PRND_MOVES = ((Gear.P, Gear.R), (Gear.R, Gear.N), (Gear.N, Gear.D), (Gear.D, Gear.N), (Gear.N, Gear.R),
              (Gear.R, Gear.P), (Gear.P, Gear.D), (Gear.D, Gear.P))


def prnd_report(as_json: bool) -> int:
    """``parkact bench control --prnd``: every move of presets/prnd.yaml on both motor sets,
    each against the bang-bang time on the same plant (its yardstick), with its move class."""
    import json

    from parkact_common.config import config_path
    from parkact_controller.actuator import move_class
    prnd = config_path("presets/prnd.yaml")
    cp = load_controller_params(files=[prnd])
    stroke_m = max(cp.gear_positions_m[g] for g in cp.gears) - cp.p_m
    rows = []
    for name, preset in (("chosen", ""), ("filtered_test", "presets/motor_filtered_test.yaml")):
        pp = load_plant_params(files=[prnd, *([config_path(preset)] if preset else [])])
        rigs: dict[Gear, MoveRig] = {}
        for start, gear in PRND_MOVES:
            if start not in rigs:
                rigs[start] = MoveRig(pp, cp, start)
            rig = rigs[start]
            s_m, t_m = cp.gear_positions_m[start], cp.gear_positions_m[gear]
            m = rig.run(cp, gear)
            bb = bang_bang_time(pp, s_m, t_m, cp.supply_voltage_v)
            rows.append({"motor_set": name, "move": f"{start.name}->{gear.name}", "move_class": move_class(start, gear),
                         "settle_s": m.settle_s, "bangbang_s": bb, "settle_ratio": m.settle_s / bb,
                         "overshoot_frac": m.overshoot_frac,
                         "overshoot_stroke_frac": m.overshoot_frac * abs(t_m - s_m) / stroke_m,
                         "final_error_m": m.final_error_m, "reached": m.reached})
    # "every move within 2 % of its stroke": of the move's own, stricter than the whole stroke's
    def worst(of):
        return {"moves": len(of), "worst_settle_ratio": max(r["settle_ratio"] for r in of),
                "max_overshoot_frac": max(r["overshoot_frac"] for r in of),
                "max_abs_final_error_m": max(abs(r["final_error_m"]) for r in of)}
    f = {"rows": rows, **worst(rows), "max_overshoot_stroke_frac": max(r["overshoot_stroke_frac"] for r in rows),
         "moves_within_spec": sum(1 for r in rows if r["reached"] and r["overshoot_frac"] <= 0.02
                                  and abs(r["final_error_m"]) <= 50e-6),
         "classes": {c: worst([r for r in rows if r["move_class"] == c]) for c in dict.fromkeys(r["move_class"] for r in rows)}}
    if as_json:
        print(json.dumps(f, default=float))
        return 0
    for r in rows:
        print(f"  {r['motor_set']:13s} {r['move']:6s} ({r['move_class']:10s}) settle {r['settle_s'] * 1e3:6.1f} ms  "
              f"bang-bang {r['bangbang_s'] * 1e3:6.1f} ms  ratio {r['settle_ratio']:4.2f}  overshoot "
              f"{r['overshoot_frac'] * 100:4.2f} % of the move  final error {r['final_error_m'] * 1e6:+5.0f} um")
    for name, c in f["classes"].items():
        print(f"  {name:12s} {c['moves']:2d} moves: worst ratio {c['worst_settle_ratio']:4.2f}, overshoot "
              f"<= {c['max_overshoot_frac'] * 100:4.2f} % of the move, |final error| <= "
              f"{c['max_abs_final_error_m'] * 1e6:.0f} um")
    print(f"{f['moves_within_spec']} of {f['moves']} moves within 2 % of their stroke and 50 um")
    return 0
