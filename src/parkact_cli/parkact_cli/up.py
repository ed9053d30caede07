"""``parkact up``: the three nodes, running until a signal stops them."""
from __future__ import annotations

import signal
import time
from pathlib import Path

from .common import fail, run_stem


def add_parsers(sub) -> None:
    p = sub.add_parser("up", help="start the three nodes and keep them running (real time)")
    p.add_argument("--lockstep", action="store_true", help="lockstep sim time (runs as fast as it can)")
    p.add_argument("--params", action="append", default=[], metavar="FILE")
    p.set_defaults(func=cmd_up)


def cmd_up(args) -> int:
    import rclpy

    from parkact_bringup.lifecycle import LifecycleError
    from parkact_bringup.stack import Stack
    timing = "lockstep" if args.lockstep else "realtime"
    log_dir = Path(run_stem("up") + "-logs")
    log_dir.mkdir(parents=True)
    stack = Stack(timing=timing, log_dir=log_dir,
                  extra_params={n: [Path(p) for p in args.params] for n in ("plant", "controller", "selector")})

    def stop(signum, frame):
        raise KeyboardInterrupt
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, stop)
    rclpy.init()
    node = rclpy.create_node("parkact_launcher")
    code = 0
    try:
        stack.start()
        stack.bring_up(node, lambda t: rclpy.spin_once(node, timeout_sec=t))
        print(f"parkact: plant, controller and selector running ({timing}); Ctrl-C stops them; logs in {log_dir}",
              flush=True)
        while True:
            time.sleep(0.5)
            stack.check_alive()
    except KeyboardInterrupt:
        pass
    except (RuntimeError, LifecycleError, FileNotFoundError) as exc:
        code = fail(str(exc), 1)
    finally:
        codes = stack.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    print(f"parkact: stopped ({codes}); logs in {log_dir}")
    return code
