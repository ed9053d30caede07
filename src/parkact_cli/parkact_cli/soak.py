"""``parkact soak``: N P<->not-P cycles in lockstep."""
from __future__ import annotations

import json
import sys

from .common import gear_name, state_name



def add_parsers(sub) -> None:
    p = sub.add_parser("soak", help="N P<->not-P cycles in lockstep: faults, shift-time spread, memory growth")
    p.add_argument("--cycles", type=int, default=100)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_soak)


def cmd_soak(args) -> int:
    if args.cycles < 1:
        print("parkact: soak: --cycles must be >= 1", file=sys.stderr)
        return 2
    from parkact_bringup.soak import run_soak
    from parkact_ros.node_main import ros_session

    def progress(r):
        st = r.status
        print(f"  t={r.t_s:7.1f} s  {state_name(st.state) if st else '?':10s} {gear_name(st.gear) if st else '':6s}", flush=True)
    try:
        with ros_session():
            res = run_soak(args.cycles, None if args.json else progress)
    except (TimeoutError, RuntimeError) as exc:
        print(f"parkact: soak: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(res))
    else:
        print(f"{res['cycles']} cycles, {res['sim_s']:.1f} s simulated in {res['wall_s']:.1f} s wall; "
              f"ends {res['final_state']} in {res['final_gear']}; faults: {', '.join(res['faults']) or 'none'}")
        for k, s in res["shifts"].items():
            if s["n"]:
                print(f"  {k:11s} {s['n']:5d} shifts  mean {s['mean_s'] * 1e3:7.2f} ms  min {s['min_s'] * 1e3:7.2f}  "
                      f"p99 {s['p99_s'] * 1e3:7.2f}  max {s['max_s'] * 1e3:7.2f}  spread (max-min)/mean "
                      f"{s['spread_frac'] * 100:.2f} %, std/mean {s['cv_frac'] * 100:.2f} %  (slowest requested at {', '.join(f'{t:.1f}' for t in s['slowest_at_s'])} s)")
        for n, m in res["memory"].items():
            g = m["growth_mb"]
            print(f"  {n:11s} RSS {m['start_mb'] or 0:7.1f} -> {m['end_mb'] or 0:7.1f} MB"
                  + (f"  ({g:+.2f} MB)" if g is not None else ""))
    n_shifts = sum(s["n"] for s in res["shifts"].values())
    ok = not res["faults"] and n_shifts == res["shifts_expected"]
    return 0 if ok else 1
