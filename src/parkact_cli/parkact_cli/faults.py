"""``parkact faults``: the fault x phase matrix."""
from __future__ import annotations

import json
import sys
import time



def add_parsers(sub) -> None:
    p = sub.add_parser("faults", help="fault x phase matrix: detection, reaction, outcome (the stack in lockstep)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--core", action="store_true", help="plant faults on the closed-loop core only (no DDS, seconds)")
    p.add_argument("--fault", action="append", help="only this fault (repeatable)")
    p.add_argument("--phase", action="append", help="only this phase (repeatable)")
    p.add_argument("--only", action="append", metavar="FAULT:PHASE", help="only this row (repeatable)")
    p.add_argument("--jobs", type=int, default=1, help="rows at a time, each on its own ROS_DOMAIN_ID")
    p.add_argument("--spec", help="matrix file (default config/faults.yaml)")
    p.add_argument("--set", action="append", metavar="NODE:NAME=VALUE",
                   help="a parameter override for the stack rows, e.g. plant:node.watchdog_reaction=brake")
    p.set_defaults(func=cmd_faults)


def cmd_faults(args) -> int:
    from parkact_common.params_io import ParameterError

    from parkact_sim.fault_judge import CORE_FAULTS, FAULTS, KNOWN_UNMET, load_spec, run_core_case
    try:
        spec = load_spec(args.spec)
    except (OSError, ParameterError, KeyError, TypeError, ValueError) as exc:
        print(f"parkact: faults: bad matrix file: {exc}", file=sys.stderr)
        return 2
    from parkact_common.params_io import parse_override
    try:
        overrides = parse_override(args.set or [], ("plant", "controller", "selector"))
    except ParameterError as exc:
        print(f"parkact: faults: --set {exc}", file=sys.stderr)
        return 2
    faults = args.fault or list(CORE_FAULTS if args.core else FAULTS)
    phases = args.phase or list(spec.phases)
    cases = [(f, p) for f in faults for p in phases]
    if args.only:
        cases = [tuple(c.split(":", 1)) for c in args.only]
    bad = [c for c in cases if len(c) != 2 or c[0] not in FAULTS or c[1] not in spec.phases
           or (args.core and c[0] not in CORE_FAULTS)]
    if bad:
        print(f"parkact: faults: unknown case(s) {bad}; faults {', '.join(CORE_FAULTS if args.core else FAULTS)}; "
              f"phases {', '.join(spec.phases)}", file=sys.stderr)
        return 2

    def show(r):
        det = "-" if r.detect_s is None else f"{r.detect_s * 1e3:.0f} ms"
        print(f"{'PASS' if r.passed else 'FAIL'} {r.fault:22s} {r.phase:17s} {det:>8s}  {r.observed}", flush=True)
        if not r.passed:
            print(f"     required: {r.required}", flush=True)
            if (r.fault, r.phase) in KNOWN_UNMET:
                print(f"     known: {KNOWN_UNMET[(r.fault, r.phase)]} (the physics; README, the fault matrix)", flush=True)
    quiet = args.json
    if args.core:
        if not quiet:
            print("fault x phase on the closed-loop core (plant + controller, no DDS)")
        rows = [run_core_case(f, p, spec) for f, p in cases]
        if not quiet:
            for r in rows:
                show(r)
    else:
        from parkact_bringup.fault_matrix_ros import run_stack_matrix
        if not quiet:
            print(f"fault x phase on the stack: three node processes in lockstep over DDS, "
                  f"{len(cases)} rows, {args.jobs} at a time")
        t0 = time.monotonic()
        rows = run_stack_matrix(cases, spec, jobs=args.jobs, progress=None if quiet else show,
                                overrides=overrides, sets=args.set or [])
        if not quiet:
            print(f"({time.monotonic() - t0:.0f} s)")
    if args.json:
        print(json.dumps([r.as_dict() for r in rows]))
    else:
        print(f"{sum(r.passed for r in rows)} of {len(rows)} as required")
    return 0 if all(r.passed for r in rows) else 1
