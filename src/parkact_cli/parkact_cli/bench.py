"""``parkact bench``: performance figures, each beside its yardstick."""
from __future__ import annotations

import json
import sys

from .common import fail


def add_parsers(sub) -> None:
    p = sub.add_parser("bench", help="performance figures: plant, control, stack, floor, record, identify, rig, sweep")
    p.add_argument("what", choices=("plant", "control", "stack", "floor", "record", "identify", "rig", "sweep"),
                   help="floor: the real-time plant's loop without ROS (what the machine itself misses)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--duration", type=float, default=60.0, help="stack, floor, rig, record: seconds of the real-time run")
    p.add_argument("--load", type=int, default=0, metavar="N",
                   help="record: also the demo beside N busy processes (the first under SCHED_FIFO where permitted)")
    p.add_argument("--rounds", type=int, default=3, metavar="N",
                   help="stack: each figure the best of N runs, the real-time ones alternating with their floor (default 3)")
    p.add_argument("--foxglove", action="store_true", help="stack: also the lockstep runs with the Foxglove bridge beside them")
    p.add_argument("--samples", type=int, default=48, help="sweep: samples of the 1- and 2-worker runs")
    p.add_argument("--cases", type=int, default=0, metavar="N",
                   help="identify: also N hidden plants drawn at random, identified, judged against their truth")
    p.add_argument("--full", action="store_true", help="sweep: also time a 10 000-sample sweep on all cores")
    p.add_argument("--prnd", action="store_true",
                   help="control: every move of presets/prnd.yaml (P, R, N, D) on both motor sets")
    p.add_argument("--corners", action="store_true",
                   help="control: the shipped gains at every corner of supply x temperature x motor set")
    p.set_defaults(func=cmd_bench)


def cmd_bench(args) -> int:
    from parkact_bringup.stack import AnotherStackError
    try:
        return _bench(args)
    except AnotherStackError as exc:               # (a stack already on this ROS domain)
        return fail(f"bench {args.what}: {exc}", 1)


def _bench(args) -> int:
    if args.what == "plant":
        from parkact_sim.bench_plant import bench_plant
        return bench_plant(args.json)
    if args.what == "control" and args.prnd:
        from parkact_sim.control_metrics import prnd_report
        return prnd_report(args.json)
    if args.what == "control" and args.corners:
        from parkact_sim.control_metrics import corner_summary
        return corner_summary(args.json)
    if args.what == "control":
        from parkact_sim.control_metrics import control_report
        rows = control_report()
        if args.json:
            print(json.dumps(rows["chosen"] | {"filtered_test": rows["filtered_test"]}))
        else:
            print("P -> not-P, customer gearbox, 12 mm (closed-loop simulation of the plant and controller cores)")
            for name, r in rows.items():
                print(f"  {name:14s} settle {r['settle_s'] * 1e3:6.1f} ms  bang-bang {r['bangbang_s'] * 1e3:6.1f} ms  "
                      f"ratio {r['settle_ratio']:.2f}  overshoot {r['overshoot_frac'] * 100:.2f} %  "
                      f"final error {r['final_error_m'] * 1e6:+.1f} um  spring loading {r['spring_load_s'] * 1e3:.0f} ms, "
                      f"peak {r['spring_load_peak_a']:.1f} A")
        return 0
    if args.what == "sweep":
        from parkact_sim.bench_sweep import bench_sweep
        if not 4 <= args.samples <= 100_000:
            print(f"parkact bench: --samples {args.samples} outside [4, 100000]", file=sys.stderr)
            return 2
        return bench_sweep(args.json, args.samples, args.full)
    if args.what == "identify":
        from parkact_sim.bench_identify import bench_identify
        if not 0 <= args.cases <= 1000:
            print(f"parkact bench: --cases {args.cases} outside [0, 1000]", file=sys.stderr)
            return 2
        return bench_identify(args.json, args.cases)
    if args.what == "rig":
        from parkact_bringup.bench_rig import bench_rig
        if not 0.0 < args.duration <= 3600.0:
            print(f"parkact bench: --duration {args.duration} outside (0, 3600] s", file=sys.stderr)
            return 2
        return bench_rig(args.json, args.duration)
    if args.what in ("stack", "floor"):
        from parkact_sim.loop_floor import MAX_DURATION_S
        if not 0.0 < args.duration <= MAX_DURATION_S:
            print(f"parkact bench: --duration {args.duration} outside (0, {MAX_DURATION_S:g}] s", file=sys.stderr)
            return 2
    if args.what == "stack":
        from parkact_bringup.bench_ros import bench_stack
        if args.rounds < 1:
            print("parkact: --rounds must be at least 1", file=sys.stderr)
            return 2
        return bench_stack(args.json, args.duration, rounds=args.rounds, foxglove=args.foxglove)
    if args.what == "floor":
        from parkact_sim.loop_floor import bench_floor
        return bench_floor(args.json, args.duration)
    from parkact_bringup.bench_ros import bench_record
    if not 0 <= args.load <= 16:
        print(f"parkact bench: --load {args.load} outside [0, 16]", file=sys.stderr)
        return 2
    return bench_record(args.json, load=args.load, realtime_s=args.duration)
