"""``python -m parkact_sim.loop_floor``: the real-time plant's loop without ROS, the floor the
machine sets.

The same deadlines (:class:`parkact_common.deadline.Deadlines`), scheduling (SCHED_FIFO at
``node.realtime_fifo_priority``), rest between ticks (:class:`parkact_common.deadline.Rest`,
``node.realtime_rest_s``), garbage-collector freeze and warm-up as the plant node in real time;
each tick steps the plant core one control period (open loop, the voltage cycle of
``parkact bench plant``), and nothing else runs. What this misses, the machine misses (a late
wake-up, a vCPU the host takes away); what the plant node misses beyond it is the middleware's
and the other nodes'. ``parkact bench stack`` runs both, one after the other;
``parkact bench floor`` this alone.

Prints one line in the plant node's format: ``real-time loop (<scheduling>), after the first
<warm-up> s: <Deadlines.summary()>``.
"""
from __future__ import annotations

import argparse
import gc
import json
import sys
import time

from parkact_common.deadline import Deadlines, LastStep, Rest, set_fifo_priority
from parkact_plant.params import load_plant_node_params, load_plant_params
from parkact_plant.plant import Plant

from parkact_sim.bench_plant import schedule


MAX_DURATION_S = 3600.0


def run_floor(duration_s: float) -> tuple[Deadlines, str, float]:
    """Tick the plant core for ``duration_s`` after the plant's warm-up, as the real-time plant
    node does. Returns the deadlines (their figures leave out the warm-up), the scheduling
    obtained and the warm-up, s."""
    node = load_plant_node_params()
    period_s = node.control_period_s
    warmup_s = node.realtime_stats_after_s
    plant = Plant(load_plant_params())
    volts = [float(v) for v in schedule()]
    plant.step(period_s, 0.0, False)                  # compile the kernel before the clock starts
    note = set_fifo_priority(node.realtime_fifo_priority)
    rest = Rest(node.realtime_rest_s if note.startswith("SCHED_FIFO") else None)
    gc.collect()
    gc.freeze()
    deadlines = Deadlines(period_s)
    step, clock = LastStep(deadlines.clock), deadlines.clock
    ticks_total = int(round((warmup_s + duration_s) / period_s))
    warmup_ticks = int(round(warmup_s / period_s))
    k = 0
    while k < ticks_total:
        until = deadlines.until_next()
        if until <= 0.0:
            deadlines.run(lambda _late_s: plant.step(period_s, volts[k % len(volts)], True), step)
            rest.ticked()
            k += 1
            if k == warmup_ticks:
                deadlines.reset_stats()
            continue
        block_s = rest.block_s(until)
        if block_s > 0.0:
            t0 = clock()
            time.sleep(block_s)
            step.done("wake-up", t0)
        else:
            step.polled()
    return deadlines, note, warmup_s


def bench_floor(as_json: bool, duration_s: float) -> int:
    """``parkact bench floor``: the loop for ``duration_s`` in this process, then its figures
    (JSON keys as ``parkact bench stack``'s ``floor_*``)."""
    from parkact_sim.loop_figures import LOOP_CAUSES, loop_json, loop_text
    deadlines, note, _ = run_floor(duration_s)
    figures = deadlines.figures() | {"priority": note}
    if as_json:
        print(json.dumps(loop_json("floor", figures)))
    else:
        print(loop_text("the real-time plant's loop without ROS", figures))
        print(LOOP_CAUSES)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m parkact_sim.loop_floor", description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds measured, after the warm-up (default 60)")
    args = ap.parse_args(argv)
    from parkact_common.parent import die_with_parent
    die_with_parent()                         # started by a command: ends with it
    if not 0.0 < args.duration <= MAX_DURATION_S:
        print(f"loop_floor: --duration {args.duration} outside (0, {MAX_DURATION_S:g}] s", file=sys.stderr)
        return 2
    deadlines, note, _ = run_floor(args.duration)
    print(json.dumps(deadlines.figures() | {"priority": note}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
