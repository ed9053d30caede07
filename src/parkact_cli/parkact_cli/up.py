"""``parkact up``: the three nodes, running until a signal stops them."""
from __future__ import annotations

import argparse
from pathlib import Path

from .common import add_foxglove_options, add_timing_options, fail, foxglove_note, foxglove_port, run_stem, timing_note


def add_parsers(sub) -> None:
    p = sub.add_parser("up", help="start the three nodes and keep them running (paced lockstep sim time)")
    add_timing_options(p, "paced lockstep sim time")
    p.add_argument("--lockstep", action="store_true", help=argparse.SUPPRESS)     # the default since 0.3
    p.add_argument("--params", action="append", default=[], metavar="FILE")
    p.add_argument("--rig", metavar="PORT", help="the real plant: the rig node on this serial port (or an "
                   "MCU emulator's link) instead of the simulation; the stack then runs on the wall clock")
    add_foxglove_options(p)
    p.set_defaults(func=cmd_up)


def cmd_up(args) -> int:
    from parkact_bringup.launch_ros import up
    from parkact_bringup.lifecycle import LifecycleError
    timing = "realtime" if (args.realtime or args.rig) and not args.lockstep else "lockstep"
    log_dir = Path(run_stem("up") + "-logs")
    log_dir.mkdir(parents=True)
    try:
        plant = f"the rig on {args.rig}" if args.rig else "plant"
        note = "wall clock" if args.rig else timing_note(timing, args.rtf)
        codes = up(timing, log_dir, {n: [Path(p) for p in args.params] for n in ("plant", "controller", "selector")},
                   lambda: print(f"parkact: {plant}, controller and selector running ({note}); "
                                 f"Ctrl-C stops them; logs in {log_dir}{foxglove_note(args)}", flush=True),
                   real_time_factor=args.rtf, rig_port=args.rig, foxglove_port=foxglove_port(args))
    except (RuntimeError, LifecycleError, FileNotFoundError) as exc:
        return fail(f"{exc} (logs in {log_dir})", 1)
    print(f"parkact: stopped ({codes}); logs in {log_dir}")
    return 0
