"""A real-time loop's figures (``Deadlines.figures``) as the benchmarks print and key them."""
from __future__ import annotations


def loop_json(prefix: str, f: dict) -> dict:
    """A real-time loop's figures (:func:`parse_loop_summary`, ``Deadlines.figures``) as the
    benchmarks' JSON keys, ``<prefix>_p99_period_error_s`` and so on."""
    return {f"{prefix}_p50_period_error_s": f["p50_s"], f"{prefix}_p99_period_error_s": f["p99_s"],
            f"{prefix}_max_period_error_s": f["max_s"], f"{prefix}_missed_periods": f["missed"],
            f"{prefix}_ticks": f["ticks"], f"{prefix}_priority": f["priority"],
            f"{prefix}_missed_by_cause": f["missed_by_cause"]}


def loop_text(label: str, f: dict, extra: str = "") -> str:
    """A real-time loop's figures as one line of text."""
    causes = ", ".join(f"{k} {n}" for k, n in f["missed_by_cause"].items()) or "none"
    return (f"{label}: {f['ticks']} periods ({f['priority']}): period error (tick start after its deadline) p50 "
            f"{f['p50_s'] * 1e6:.0f} us, p99 {f['p99_s'] * 1e6:.0f} us, max {f['max_s'] * 1e6:.0f} us; "
            f"missed periods {f['missed']} ({f['late']} ticks a period or more late, {f['lost']} lost{extra}; "
            f"by cause: {causes})")


LOOP_CAUSES = ("(causes: wake-up = a rest between ticks that ended late, tick = the tick itself ran long, "
               "executor = ROS housekeeping, take = taking and handling commands, preempted = the loop's "
               "thread was off the CPU between its steps)")


def combine(runs: list[dict]) -> dict:
    """Runs of one loop as one: counts summed, the worst max; p50 and p99 are the worst run's
    (each run keeps only its own percentiles: an upper bound)."""
    out = dict(runs[0])
    for key in ("ticks", "late", "lost", "missed"):
        out[key] = sum(r[key] for r in runs)
    for key in ("p50_s", "p99_s", "max_s"):
        out[key] = max(r[key] for r in runs)
    out["missed_by_cause"] = {}
    for r in runs:
        for cause, n in r["missed_by_cause"].items():
            out["missed_by_cause"][cause] = out["missed_by_cause"].get(cause, 0) + n
    return out
