"""``parkact up``: the three nodes, running until a signal stops them."""
from __future__ import annotations

from pathlib import Path

from .common import fail, run_stem


def add_parsers(sub) -> None:
    p = sub.add_parser("up", help="start the three nodes and keep them running (real time)")
    p.add_argument("--lockstep", action="store_true", help="lockstep sim time (runs as fast as it can)")
    p.add_argument("--params", action="append", default=[], metavar="FILE")
    p.set_defaults(func=cmd_up)


def cmd_up(args) -> int:
    from parkact_bringup.launch_ros import up
    from parkact_bringup.lifecycle import LifecycleError
    timing = "lockstep" if args.lockstep else "realtime"
    log_dir = Path(run_stem("up") + "-logs")
    log_dir.mkdir(parents=True)
    try:
        codes = up(timing, log_dir, {n: [Path(p) for p in args.params] for n in ("plant", "controller", "selector")},
                   lambda: print(f"parkact: plant, controller and selector running ({timing}); Ctrl-C stops them; "
                                 f"logs in {log_dir}", flush=True))
    except (RuntimeError, LifecycleError, FileNotFoundError) as exc:
        return fail(f"{exc} (logs in {log_dir})", 1)
    print(f"parkact: stopped ({codes}); logs in {log_dir}")
    return 0
