"""A recording as parameter identification reads it: commands and sensor readings by their
stamps (:class:`parkact_sim.run_data.RunData`). No rclpy, and never the ground truth.

The controller stamps each command with the sample it answers (time t_k) and the bridge holds
it over [t_k, t_k+1); the sensors stamped t_k+1 are what came of it. Periods whose command or
following sample is missing (a lost sample in real time) split the run: each unbroken
stretch is a run of its own (identification fits them together), and the note says so.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from parkact_sim.run_data import RunData, RunDataError

from .reader import iter_topic, read_bag
from .schema import BagError

NEEDED = ("/parkact/motor_command", "/parkact/position", "/parkact/current")


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def run_from_bag(path: str | Path, min_periods: int = 200) -> tuple[list[RunData], str]:
    """``(runs, note)`` from a recording: one run per unbroken stretch of at least
    ``min_periods``; :class:`RunDataError` with a one-line reason."""
    try:
        bag = read_bag(path, list(NEEDED) + ["/parkact/supply"])
    except BagError as exc:
        raise RunDataError(str(exc)) from None
    missing = [t for t in NEEDED if t not in bag.topics or not bag.of(t)]
    if missing:
        raise RunDataError(f"{path}: no {', '.join(missing)} recorded: identification needs the commands, "
                           "position and current")
    try:
        cmd = {_ns(d.header.stamp): (d.voltage, d.enable)
               for _, d in iter_topic(bag, "/parkact/motor_command", ("header", "voltage", "enable"))}
        pos = {_ns(d.header.stamp): d.position[0]
               for _, d in iter_topic(bag, "/parkact/position", ("header", "position")) if len(d.position)}
        cur = {_ns(d.header.stamp): d.current for _, d in iter_topic(bag, "/parkact/current", ("header", "current"))}
        sup = ({_ns(d.header.stamp): d.voltage for _, d in iter_topic(bag, "/parkact/supply", ("header", "voltage"))}
               if "/parkact/supply" in bag.topics else {})
    except BagError as exc:
        raise RunDataError(str(exc)) from None
    stamps = np.array(sorted(pos))
    if len(stamps) < 10:
        raise RunDataError(f"{path}: {len(stamps)} position samples: too short to tell anything")
    period_ns = int(np.median(np.diff(stamps)))
    # period k: the command stamped t, the samples stamped t + period
    rows = []
    for t in sorted(cmd):
        nxt = t + period_ns
        ok = nxt in pos and nxt in cur
        rows.append((t, ok))
    stretches, start = [], None
    for k, (_, ok) in enumerate(rows + [(0, False)]):
        if ok and start is None:
            start = k
        elif not ok and start is not None:
            if k - start >= min_periods:
                stretches.append((start, k))
            start = None
    if not stretches:
        raise RunDataError(f"{path}: no stretch of {min_periods} periods with both a command and the samples after it")
    used = sum(b - a for a, b in stretches)
    note = "" if used == len(rows) else (f"{len(stretches)} unbroken stretch{'es' if len(stretches) > 1 else ''} "
                                         f"of {used} of {len(rows)} periods (samples or commands missing elsewhere: "
                                         "each stretch is fitted on its own)")
    if bag.recovered:
        note = "; ".join(x for x in (bag.note, note) if x)
    runs = []
    for a, b in stretches:
        use = [rows[k][0] for k in range(a, b)]
        nxt = [t + period_ns for t in use]
        runs.append(RunData(period_ns * 1e-9, np.array(nxt) * 1e-9,
                            np.array([cmd[t][0] for t in use], dtype=float), np.array([bool(cmd[t][1]) for t in use]),
                            np.array([sup.get(t, np.nan) for t in nxt], dtype=float),
                            np.array([pos[t] for t in nxt], dtype=float), np.array([cur[t] for t in nxt], dtype=float),
                            str(path) if len(stretches) == 1 else f"{path} [{nxt[0] * 1e-9:.3f}, {nxt[-1] * 1e-9:.3f}] s"))
    return runs, note
