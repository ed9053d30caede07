"""``parkact soak``: N P <-> not-P cycles in lockstep; faults, shift-time spread, memory growth.

Every request is scheduled before the run starts (as a scenario is), so the shift times come
from the controller's own status stamps: request time to READY in the asked gear (what the
driver is told), exact to a control period. Their spread is given as (max - min) / mean and as
std / mean. Memory is each node process's resident set (``/proc/PID/status`` VmRSS) after
the warm-up cycles and at the end.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import yaml

from parkact_common.codes import Gear, State, fault_names
from parkact_common.config import config_path

from parkact_sim.closed_loop import Event


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def schedule(cycles: int, cfg: dict) -> tuple[list[Event], float]:
    events = []
    t = float(cfg["first_request_s"])
    for _ in range(cycles):
        for gear in (Gear.NOT_P, Gear.P):
            events.append(Event(round(t, 6), "gear", int(gear)))
            t += float(cfg["half_cycle_s"])
    return events, t + float(cfg["half_cycle_s"])


def shift_times(events: list[Event], status_log) -> dict[str, list[tuple[float, float]]]:
    """Per direction, ``(request time, time to the first READY in the asked gear after it)``;
    a shift that never reports READY in its gear is missing, not invented."""
    ready = [(t, gear) for t, state, gear, faults, _ in status_log if state == State.READY]
    out = {"p_to_not_p": [], "not_p_to_p": []}
    k = 0
    for ev in events:
        while k < len(ready) and ready[k][0] <= ev.t_s + 1e-9:
            k += 1
        j = next((i for i in range(k, len(ready)) if ready[i][1] == ev.value), None)
        if j is not None:
            out["p_to_not_p" if ev.value == Gear.NOT_P else "not_p_to_p"].append((ev.t_s, ready[j][0] - ev.t_s))
    return out


def run_soak(cycles: int, progress=None, cfg: dict | None = None) -> dict:
    """Run the soak (rclpy initialised by the caller); returns the figures."""
    from parkact_bringup.scenario_node import ScenarioRunner
    from .stack import Stack
    cfg = cfg or yaml.safe_load(config_path("soak.yaml").read_text())
    events, duration = schedule(cycles, cfg)
    warm_t = float(cfg["first_request_s"]) + 2 * float(cfg["half_cycle_s"]) * min(cycles, int(cfg["warmup_cycles"]))
    stack = Stack(overrides={"plant": {"node": {"truth_every_n": int(cfg["truth_every_n"])}}}, real_time_factor=0.0)
    runner = None
    mem: dict[str, dict] = {}
    wall0 = time.monotonic()
    try:
        stack.start()
        runner = ScenarioRunner(events, duration, name="parkact_soak")
        runner.wait_ready(stack, timeout_s=60.0 + 0.1 * len(events))      # the requests are handed over first
        pids = {n: p.pid for n, p in stack.procs.items()}
        marks = {"next": 0.0}

        def tick(r):
            if "start" not in marks and r.t_s >= warm_t:
                marks["start"] = True
                for n, pid in pids.items():
                    mem[n] = {"start_mb": rss_mb(pid)}
            if progress and r.t_s >= marks["next"]:
                progress(r)
                marks["next"] += 10.0
            return False
        runner.run(wall_timeout_s=max(120.0, 20.0 * duration), tick=tick)
        for n, pid in pids.items():
            end = rss_mb(pid)
            m = mem.setdefault(n, {"start_mb": None})
            m["end_mb"] = end
            m["growth_mb"] = None if end is None or m["start_mb"] is None else end - m["start_mb"]
        stack.check_alive()
        log = list(runner.status_log)
        faults = sorted({fault_names(f) for _, _, _, f, _ in log if f})
        times = shift_times(events, log)
        spread = {}
        for k, v in times.items():
            at = np.asarray([t for t, _ in v])
            a = np.asarray([d for _, d in v])
            spread[k] = {"n": int(len(a)), "mean_s": float(a.mean()) if len(a) else None,
                         "min_s": float(a.min()) if len(a) else None, "max_s": float(a.max()) if len(a) else None,
                         "p1_s": float(np.percentile(a, 1)) if len(a) else None,
                         "p99_s": float(np.percentile(a, 99)) if len(a) else None,
                         # (max - min) / mean: the figure, every shift counted
                         "spread_frac": float((a.max() - a.min()) / a.mean()) if len(a) else None,
                         # std / mean: one control period is 0.6-0.9 % of a shift, so the range
                         # above is never below that; this one is
                         "cv_frac": float(a.std() / a.mean()) if len(a) else None,
                         "slowest_at_s": [float(at[i]) for i in np.argsort(a)[-3:][::-1]] if len(a) else []}
        st = runner.status
        return {"cycles": cycles, "sim_s": runner.t_s, "wall_s": time.monotonic() - wall0,
                "faults": faults, "final_state": State(st.state).name, "final_gear": Gear(st.gear).name,
                "shifts": spread, "shifts_expected": 2 * cycles,
                "shift_spread_frac": max((s["spread_frac"] or 0.0) for s in spread.values()),
                "shift_cv_frac": max((s["cv_frac"] or 0.0) for s in spread.values()),
                "memory": mem,
                "max_growth_mb": max((m["growth_mb"] or 0.0) for m in mem.values()) if mem else None}
    finally:
        stack.stop()
        if runner is not None:
            runner.destroy_node()
