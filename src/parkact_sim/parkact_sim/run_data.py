"""What a rig records, as identification and validation read it (no ROS here).

A run is a sequence of control periods k = 0 .. N-1 of ``period_s``. Over period k the bridge
was asked ``voltage_v[k]`` (``enable[k]``); at its end the sensors read ``position_m[k]`` (the
drive runner: the rig's potentiometer) and ``current_a[k]``, and the supply ``supply_v[k]``
(NaN where the recording has none: the model then takes the nominal supply). Nothing here is
ground truth: a rig has none, so identification never reads it.

Sources: a closed-loop trajectory (:mod:`parkact_sim.closed_loop`), a recording
(:mod:`parkact_bag.run_input`), or a CSV as a lab's DAQ exports it (:func:`from_csv`).
"""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: the CSV columns: name -> (unit, required)
CSV_COLUMNS = {"time_s": ("s", True), "voltage_v": ("V, commanded mean armature voltage", True),
               "current_a": ("A, measured", True), "position_m": ("m, measured drive-runner position", True),
               "enable": ("0/1, bridge enabled (default: 1 where voltage_v != 0)", False),
               "supply_v": ("V, measured supply (default: nominal)", False)}


class RunDataError(ValueError):
    """A recording that cannot be used: the reason in one line."""


@dataclass
class RunData:
    period_s: float
    t_s: np.ndarray          # end of each period
    voltage_v: np.ndarray
    enable: np.ndarray       # bool
    supply_v: np.ndarray     # NaN: not recorded
    position_m: np.ndarray
    current_a: np.ndarray
    source: str

    def __post_init__(self):
        n = len(self.t_s)
        for name in ("voltage_v", "enable", "supply_v", "position_m", "current_a"):
            if len(getattr(self, name)) != n:
                raise RunDataError(f"{self.source}: {name} has {len(getattr(self, name))} samples, time {n}")
        if n < 10:
            raise RunDataError(f"{self.source}: {n} periods: too short to tell anything")
        if not (np.all(np.isfinite(self.voltage_v)) and np.all(np.isfinite(self.position_m))
                and np.all(np.isfinite(self.current_a))):
            raise RunDataError(f"{self.source}: non-finite voltage, position or current samples")

    def __len__(self):
        return len(self.t_s)

    @property
    def driven(self) -> np.ndarray:
        return self.enable.astype(bool) & (self.voltage_v != 0.0)

    def excitation(self) -> str | None:
        """Why the run cannot inform a model, or None: nothing driven, or one constant voltage."""
        d = self.driven
        if not d.any():
            return "the motor is never driven"
        if np.ptp(self.voltage_v[d]) < 1e-6 and np.ptp(self.position_m) < 1e-4:
            return "one constant voltage and no motion"
        return None


def from_trajectory(tr, period_s: float, source: str = "closed loop") -> RunData:
    """A :class:`parkact_sim.closed_loop.Trajectory`'s commands and sensor readings."""
    sup = tr["supply_meas"] if "supply_meas" in tr.data else np.full(len(tr), np.nan)
    return RunData(period_s, tr["t"], tr["voltage_cmd"].astype(float), tr["enable"].astype(bool), sup,
                   tr["position_meas"], tr["current_meas"], source)


def from_csv(path: str | Path) -> RunData:
    """A DAQ export: a header row naming the columns of :data:`CSV_COLUMNS`, one row per sample
    at a constant period."""
    path = Path(path)
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise RunDataError(f"{path}: cannot read as CSV: {exc}") from None
    if not rows:
        raise RunDataError(f"{path}: no data rows")
    have = set(rows[0])
    missing = [c for c, (_, req) in CSV_COLUMNS.items() if req and c not in have]
    if missing:
        raise RunDataError(f"{path}: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
                           f"(needs {', '.join(c for c, (_, r) in CSV_COLUMNS.items() if r)})")
    cols = {}
    for c in CSV_COLUMNS:
        if c in have:
            try:
                cols[c] = np.array([float(r[c]) for r in rows])
            except (TypeError, ValueError):
                raise RunDataError(f"{path}: column {c} has a value that is not a number") from None
    t = cols["time_s"]
    dt = np.diff(t)
    if not np.all(dt > 0):
        k = int(np.argmax(dt <= 0))
        raise RunDataError(f"{path}: column time_s is not increasing (row {k + 3}: {t[k + 1]} after {t[k]})")
    period = float(np.median(dt))
    if np.max(np.abs(dt - period)) > 0.05 * period:
        raise RunDataError(f"{path}: time_s is not sampled at a constant period (median {period:g} s)")
    v = cols["voltage_v"]
    enable = cols["enable"] != 0 if "enable" in cols else v != 0.0
    sup = cols.get("supply_v", np.full(len(t), np.nan))
    return RunData(period, t, v, enable, sup, cols["position_m"], cols["current_a"], str(path))


def to_csv(run: RunData, path: str | Path) -> None:
    """Write ``run`` as :func:`from_csv` reads it."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(list(CSV_COLUMNS))
        for row in zip(run.t_s, run.voltage_v, run.current_a, run.position_m, run.enable.astype(int), run.supply_v):
            w.writerow([f"{x:.9g}" for x in row])
