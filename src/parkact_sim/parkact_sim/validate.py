"""Model validation against a recording: the recorded commands re-simulated through the model,
the error per signal and per phase (the thesis's figs 7.1-7.9, as numbers). No ROS here.

NRMSE = RMS(simulated - measured) / range of the measured signal over the whole run; a phase's
error is normalised by the same range, so a phase at rest does not divide by its own ~0 span.
Phases: each drive of the motor (from its first driven period to the next rest) and the rests
between. Pass marks: ``validate`` in ``config/identify.yaml``.
"""
from __future__ import annotations

import numpy as np

from .identify import Model, load_settings
from .run_data import RunData


def phases(run: RunData, rest_periods: int) -> list[tuple[str, int, int]]:
    """``(kind, first, end)`` index ranges: ``drive`` and ``rest``, in order."""
    driven = run.driven
    out, start, kind, idle = [], 0, "drive" if driven[0] else "rest", 0
    for k in range(1, len(run)):
        if kind == "drive":
            idle = 0 if driven[k] else idle + 1
            if idle >= rest_periods:
                out.append(("drive", start, k - idle + 1))
                start, kind = k - idle + 1, "rest"
        elif driven[k]:
            out.append(("rest", start, k))
            start, kind, idle = k, "drive", 0
    out.append((kind, start, len(run)))
    return [p for p in out if p[2] > p[1]]


def validate(run: RunData, raw_params: dict, settings: dict | None = None) -> dict:
    """The model of ``raw_params`` (a plant parameter set, as ``load_params`` returns it) against ``run``."""
    settings = settings or load_settings()
    model = Model(run, raw_params, settings)
    pos, cur = model.simulate({})
    marks = settings["validate"]
    span = {"position": float(np.ptp(run.position_m)), "current": float(np.ptp(run.current_a))}
    sim = {"position": pos, "current": cur}
    meas = {"position": run.position_m, "current": run.current_a}

    def err(name, a, b):
        return float(np.sqrt(np.mean((sim[name][a:b] - meas[name][a:b]) ** 2)) / span[name]) if span[name] > 0 else float("nan")
    overall = {n: err(n, 0, len(run)) for n in sim}
    rows = []
    for kind, a, b in phases(run, int(settings["rest_periods"])):
        rows.append({"phase": kind, "start_s": float(run.t_s[a] - run.period_s), "end_s": float(run.t_s[b - 1]),
                     **{f"{n}_nrmse": err(n, a, b) for n in sim}})
    passed = {n: bool(overall[n] <= float(marks[n])) for n in sim}
    return {"source": run.source, "nrmse": overall, "limits": {n: float(marks[n]) for n in sim}, "passed": passed,
            "ok": all(passed.values()), "phases": rows, "simulated": sim}
