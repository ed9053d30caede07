"""``parkact soak``: N P<->not-P cycles in lockstep; ``--interactive``: the default stack for
minutes beside CLI-like processes and busy cores."""
from __future__ import annotations

import json
import sys

from .common import add_timing_options, gear_name, run_stem, state_name, timing_note


def add_parsers(sub) -> None:
    p = sub.add_parser("soak", help="N P<->not-P cycles in lockstep: faults, shift-time spread, memory growth")
    p.add_argument("--cycles", type=int, default=100)
    p.add_argument("--json", action="store_true")
    p.add_argument("--interactive", action="store_true",
                   help="the default stack (as parkact up) for --minutes while rclpy processes come and go "
                        "and busy processes load the cores; a Shift goal every second")
    p.add_argument("--minutes", type=float, default=10.0, help="--interactive: how long (default 10)")
    p.add_argument("--load", type=int, metavar="N", help="--interactive: busy processes (default: config/soak.yaml)")
    add_timing_options(p, "paced lockstep (--interactive)")
    p.set_defaults(func=cmd_soak)


def cmd_interactive(args) -> int:
    from pathlib import Path

    from parkact_bringup.soak_interactive import run_interactive
    from parkact_ros.node_main import ros_session
    if not args.minutes > 0:
        print("parkact: soak: --minutes must be > 0", file=sys.stderr)
        return 2
    timing = "realtime" if args.realtime else "lockstep"
    log_dir = Path(run_stem("soak") + "-logs")
    log_dir.mkdir(parents=True)
    if not args.json:
        print(f"parkact: interactive soak, {args.minutes:g} min, {timing_note(timing, args.rtf)}; logs in {log_dir}",
              flush=True)

    def progress(n, drv):
        st = drv.status
        print(f"  {n:5d} shifts  {state_name(st.state):10s} {gear_name(st.gear):6s}  latched faults "
              f"{len(drv.faults_seen)}", flush=True)
    try:
        with ros_session():
            res = run_interactive(args.minutes, timing, args.rtf, log_dir, args.load, None if args.json else progress)
    except (TimeoutError, RuntimeError) as exc:
        print(f"parkact: soak: {exc} (logs in {log_dir})", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(res))
        return 130 if res["interrupted"] else (0 if res["ok"] else 1)
    if res["interrupted"]:
        print("parkact: soak interrupted; the figures so far:")
    print(f"{res['shifts']} shifts in {res['wall_s'] / 60:.1f} min: {res['shifts_in_spec']} in spec; "
          f"latched faults {res['latched_faults']} (reset {res['resets']}), watchdog trips {res['watchdog_trips']}; "
          f"churn {res['churn']}; load {res['load']}")
    if res["shift_duration_max_s"] is not None:
        print(f"  shift p50 {res['shift_duration_p50_s'] * 1e3:.1f} ms, max {res['shift_duration_max_s'] * 1e3:.1f} ms; "
              f"final error max {res['final_error_max_m'] * 1e6:.1f} um; pacing {res['pacing']}")
    for s in res["shifts_out_of_spec"]:
        print(f"  out of spec: to {s['gear']} asked at t={s.get('requested_at_s', 0):.3f} s: {s['why']}")
    for f in res["faults"]:
        print(f"  fault at t={f['t_s']:.3f} s: {f['names']}: {f['message']}"
              + (f"; loop missed periods by cause {f['loop_missed_by_cause']}" if "loop_missed_by_cause" in f else ""))
        for text in f["preceding"]:
            print(f"      before it: {text}")
    return 130 if res["interrupted"] else (0 if res["ok"] else 1)


def cmd_soak(args) -> int:
    if args.interactive:
        return cmd_interactive(args)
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
