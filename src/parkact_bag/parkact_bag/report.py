"""``parkact report``: the model-validation view of a recorded run (thesis ch. 5, figs 7.1-7.9).

Signals come from the recording alone (decoded with its embedded schemas, no ROS needed):
cable / drive-runner position, applied voltage and current, from ``/parkact/plant/state``
when the plant was simulated, else from the sensor and command topics (a bench run).
Phases come from the controller's ``/parkact/status``: spring loading, each shift, an
emergency. Per phase: rise time (10 -> 90 % of the move), settling time (within
``band_m`` of the final position for good), overshoot (fraction of the move), peak and RMS
current, final position; the emergency's return time (until the cable is within the band
of P, from the release: the cable's last rest before the declaration). ``--compare`` aligns a second run on the phase starts and gives the NRMSE of each
signal (RMS difference over the range of the first run's signal).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from parkact_common.codes import State

from parkact_sim.metrics import overshoot_fraction, rise_time, settle_time

from .reader import Bag, iter_topic
from .schema import BagError

STATE_NAMES = {s.value: s.name for s in State}


@dataclass
class Signals:
    t: np.ndarray
    cable: np.ndarray | None       # m (None: not measured, a rig records the drive runner only)
    runner: np.ndarray
    voltage: np.ndarray
    current: np.ndarray
    source: str


def signals(bag: Bag) -> Signals:
    if "/parkact/plant/state" in bag.topics:
        truth = ("cable_position", "drive_runner_position", "motor_voltage", "motor_current")
        rows = [(m.publish_time_ns * 1e-9, *(getattr(d, f) for f in truth))
                for m, d in iter_topic(bag, "/parkact/plant/state", truth)]
        if rows:
            t, c, r, v, i = (np.asarray(x) for x in zip(*rows))
            return Signals(t, c, r, v, i, "plant ground truth (/parkact/plant/state)")
    need = ("/parkact/position", "/parkact/current")
    missing = [t for t in need if t not in bag.topics]
    if missing:
        raise BagError(f"{bag.path}: no {' or '.join(missing)} recorded (topics: {', '.join(sorted(bag.topics)) or 'none'})")
    pos = [(m.publish_time_ns * 1e-9, d.position[0]) for m, d in iter_topic(bag, "/parkact/position", ("position",)) if len(d.position)]
    cur = [(m.publish_time_ns * 1e-9, d.current) for m, d in iter_topic(bag, "/parkact/current", ("current",))]
    cmd = [(m.publish_time_ns * 1e-9, d.voltage if d.enable else 0.0) for m, d in iter_topic(bag, "/parkact/motor_command", ("voltage", "enable"))]
    if not pos:
        raise BagError(f"{bag.path}: /parkact/position has no samples")
    t = np.array([p[0] for p in pos])
    interp = (lambda rows: np.interp(t, [r[0] for r in rows], [r[1] for r in rows]) if rows else np.zeros_like(t))
    return Signals(t, None, np.array([p[1] for p in pos]), interp(cmd), interp(cur), "sensors and commands")


@dataclass
class Phase:
    kind: str            # spring_loading | shift | emergency
    start_s: float
    end_s: float
    label: str


def phases(bag: Bag) -> list[Phase]:
    if "/parkact/status" not in bag.topics:
        raise BagError(f"{bag.path}: no /parkact/status recorded: phases cannot be found")
    seq = []
    for m, d in iter_topic(bag, "/parkact/status", ("state", "target_gear")):
        if d.state not in STATE_NAMES:
            bag.count_undecodable("/parkact/status")   # decodes, but names no state: damage
            continue
        seq.append((m.publish_time_ns * 1e-9, d.state, d.target_gear))
    seq.sort()
    out: list[Phase] = []
    current = None
    last_t = seq[-1][0] if seq else 0.0
    for t, state, target in seq:
        kind = {State.SPRING_LOADING: "spring_loading", State.SHIFTING: "shift",
                State.EMERGENCY: "emergency"}.get(State(state))
        if current is not None and (kind != current.kind or kind is None):
            current.end_s = t
            out.append(current)
            current = None
        if kind is not None and current is None:
            label = {"spring_loading": "spring loading", "emergency": "emergency return",
                     "shift": "shift to " + ("not-P" if target == 1 else "P")}[kind]
            current = Phase(kind, t, last_t, label)
    if current is not None:
        out.append(current)
    return out


#: s before the EMERGENCY declaration the release may have been
RELEASE_LOOKBACK_S = 0.1


def _metrics(sig: Signals, ph: Phase, band_m: float) -> dict:
    m = (sig.t >= ph.start_s) & (sig.t <= ph.end_s + 0.05)
    x = sig.cable if sig.cable is not None else sig.runner
    if m.sum() < 2:
        return {"phase": ph.label, "start_s": ph.start_s, "duration_s": ph.end_s - ph.start_s}
    t, xs, cur = sig.t[m] - ph.start_s, x[m], sig.current[m]
    if ph.kind == "spring_loading":
        xs = sig.runner[m]
    x0, xf = xs[0], xs[-1]
    move = xf - x0
    row = {"phase": ph.label, "start_s": ph.start_s, "duration_s": ph.end_s - ph.start_s,
           "peak_current_a": float(np.abs(cur).max()), "rms_current_a": float(np.sqrt(np.mean(cur ** 2))),
           "final_position_m": float(xf)}
    if abs(move) > 1e-4:
        # the recording knows where the move ended, not what was asked: the final value is the target
        row["rise_s"] = rise_time(t, xs, x0, xf)
        settle = settle_time(t, xs, xf, band_m)
        row["settle_s"] = settle if settle != float("inf") else None      # not settled by the recording's end
        row["overshoot_frac"] = overshoot_fraction(xs, x0, xf)
    if ph.kind == "emergency" and sig.cable is not None:
        # timed from the release itself: the first motion of the cable toward P near the
        # declaration (a controller that watches the supply declares it before the cable moves;
        # one that sees the release from the position, up to ~60 ms after)
        k = np.flatnonzero((sig.t >= ph.start_s - RELEASE_LOOKBACK_S) & (sig.t <= ph.end_s))
        moving = np.flatnonzero((np.diff(sig.cable[k]) < -1e-7) & (np.abs(sig.cable[k][:-1]) > band_m)) if len(k) > 1 else []
        t_release = float(sig.t[k[moving[0]]]) if len(moving) else ph.start_s
        after = np.where((sig.t >= t_release) & (np.abs(sig.cable) <= band_m))[0]
        row["return_s"] = float(sig.t[after[0]] - t_release) if len(after) else float("nan")
        row["release_s"] = t_release
    return row


def report(bag: Bag, band_m: float = 0.1e-3) -> tuple[Signals, list[Phase], list[dict]]:
    sig = signals(bag)
    phs = phases(bag)
    return sig, phs, [_metrics(sig, p, band_m) for p in phs]


def compare(a: tuple[Signals, list[Phase]], b: tuple[Signals, list[Phase]]) -> list[dict]:
    """NRMSE per signal and phase, the second run aligned on the first's phase starts."""
    sa, pa = a
    sb, pb = b
    rows = []
    for k, (p, q) in enumerate(zip(pa, pb)):
        if p.kind != q.kind:
            break
        dur = min(p.end_s - p.start_s, q.end_s - q.start_s) + 0.05
        ma = (sa.t >= p.start_s) & (sa.t <= p.start_s + dur)
        ta = sa.t[ma] - p.start_s
        row = {"phase": p.label}
        for name in ("cable", "runner", "voltage", "current"):
            ya, yb = getattr(sa, name), getattr(sb, name)
            if ya is None or yb is None or ma.sum() < 2:
                continue
            yb_on_a = np.interp(ta, sb.t - q.start_s, yb)
            rng = np.ptp(ya[ma])
            row[name] = float(np.sqrt(np.mean((ya[ma] - yb_on_a) ** 2)) / rng) if rng > 0 else float("nan")
        rows.append(row)
    return rows


def plot(sig: Signals, phs: list[Phase], path: str, title: str, other: Signals | None = None,
         other_phases: list[Phase] | None = None, labels=("run", "compare")):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(3, 1, sharex=True, figsize=(9, 7))
    shift = 0.0
    if other is not None and phs and other_phases:
        shift = phs[0].start_s - other_phases[0].start_s
    for s, style, lab, dt in ((sig, "-", labels[0], 0.0), (other, "--", labels[1], shift)):
        if s is None:
            continue
        if s.cable is not None:
            ax[0].plot(s.t + dt, s.cable * 1e3, style, label=f"cable ({lab})")
        ax[0].plot(s.t + dt, s.runner * 1e3, style, alpha=0.7, label=f"drive runner ({lab})")
        ax[1].plot(s.t + dt, s.voltage, style, label=lab)
        ax[2].plot(s.t + dt, s.current, style, label=lab)
    ax[0].set_ylabel("displacement [mm]")
    ax[1].set_ylabel("applied voltage [V]")
    ax[2].set_ylabel("current [A]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
        for p in phs:
            a.axvspan(p.start_s, p.end_s, color="0.9", zorder=0)
    ax[0].legend(loc="upper right", fontsize=8)
    ax[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
