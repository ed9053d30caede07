"""What the verbs share: where runs go, code names, the error line."""
from __future__ import annotations

import datetime
import os
import sys
from pathlib import Path


def runs_dir() -> Path:
    root = Path(os.environ.get("PARKACT_ROOT", "."))
    d = root / "runs"
    d.mkdir(exist_ok=True)
    return d


def run_stem(name: str) -> str:
    """``runs/<name>-<time>``: one timestamp per run, for its record, plot and logs alike."""
    return str(runs_dir() / f"{name}-{datetime.datetime.now():%Y%m%d-%H%M%S}")


def real_time_factor(text: str) -> float:
    """``--rtf``: simulated seconds per wall second, >= 0 (0: unpaced)."""
    import argparse
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= value <= 1000.0:
        raise argparse.ArgumentTypeError(f"{value} outside [0, 1000] (0: as fast as it can)")
    return value


def add_timing_options(p, what: str) -> None:
    """``--realtime`` and ``--rtf``, as ``up`` and ``sim`` take them."""
    p.add_argument("--realtime", action="store_true",
                   help=f"free-running wall-clock timing (timing studies; a rig's mode) instead of {what}")
    p.add_argument("--rtf", type=real_time_factor, metavar="X",
                   help="lockstep paced at X simulated seconds per wall second (default: node.real_time_factor "
                        "in config/plant.yaml, 1.0); 0: as fast as it can")


def timing_note(timing: str, rtf) -> str:
    if timing == "realtime":
        return "real time (wall clock)"
    if rtf is None:
        return "paced lockstep (the parameter files' real-time factor)"
    return "lockstep, unpaced" if rtf == 0 else f"lockstep paced at {rtf:g}x real time"


def fail(message: str, code: int = 2) -> int:
    print(f"parkact: {message}", file=sys.stderr)
    return code


def state_name(code) -> str:
    from parkact_common.codes import State
    try:
        return State(code).name
    except ValueError:
        return str(code)


def gear_name(code) -> str:
    from parkact_common.codes import Gear
    try:
        return Gear(code).name
    except ValueError:
        return str(code)


def add_foxglove_options(p) -> None:
    """``--foxglove [--port N]``: the Foxglove bridge beside the nodes (``foxglove_port``: N or None)."""
    p.add_argument("--foxglove", action="store_true",
                   help="serve every parkact topic to Foxglove (WebSocket, foxglove.sdk.v1); a client may publish "
                        "/parkact/gear_request; layout: config/foxglove/parkact.json")
    p.add_argument("--port", type=int, default=8765, metavar="N", help="the Foxglove server's port (default 8765)")


def foxglove_port(args) -> int | None:
    """The Foxglove bridge's port, or None without ``--foxglove``."""
    return args.port if getattr(args, "foxglove", False) else None


def foxglove_note(args) -> str:
    port = foxglove_port(args)
    return f"; Foxglove: ws://127.0.0.1:{port} (layout config/foxglove/parkact.json)" if port else ""
