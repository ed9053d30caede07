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
