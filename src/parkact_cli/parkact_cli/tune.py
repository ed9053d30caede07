"""``parkact tune``: PID gains and reference limits per shift condition."""
from __future__ import annotations

from pathlib import Path



def add_parsers(sub) -> None:
    p = sub.add_parser("tune", help="optimise PID gains and reference limits per shift condition on both motor sets")
    p.add_argument("--out", default="runs/tuned_gains.yaml", help="ROS 2 params file to write")
    p.add_argument("--samples", type=int, default=200, help="global random-search samples per condition")
    p.add_argument("--iterations", type=int, default=120, help="Nelder-Mead iterations per condition")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--corners", action="store_true",
                   help="tune against every corner of supply x temperature x motor set (config/tolerances.yaml), "
                        "not the nominal plants only")
    p.add_argument("--params", action="append", default=[], metavar="FILE",
                   help="parameter files under the shipped ones, e.g. config/presets/prnd.yaml: its gears' move classes")
    p.add_argument("--move-class", action="append", dest="classes", metavar="NAME",
                   help="only this move class (repeatable): p_to_not_p, not_p_to_p, gear_to_gear")
    p.set_defaults(func=cmd_tune)


def cmd_tune(args) -> int:
    import sys

    import yaml

    from parkact_common.params_io import ParameterError
    from parkact_sim.control_metrics import tune
    try:
        gains = tune(classes=args.classes, max_iter=args.iterations, samples=args.samples, seed=args.seed,
                     at_corners=args.corners, extra_files=args.params)
    except (OSError, ParameterError, ValueError) as exc:
        print(f"parkact: tune: {exc}", file=sys.stderr)
        return 2
    out = {"controller": {"ros__parameters": {"gains": gains}}}
    Path(args.out).write_text("# written by `parkact tune`: PID gains and reference limits per condition\n"
                              + yaml.safe_dump(out, sort_keys=False))
    print(f"parkact: gains written to {args.out} (use it with --params, or copy it into config/controller.yaml)")
    return 0
