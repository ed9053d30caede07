"""A sweep's table (Parquet or CSV, by the file's suffix), its text summary and its plot."""
from __future__ import annotations

import math
from pathlib import Path

from .sweep import METRICS

TIMES = ("spring_loading_s", "p_to_not_p_s", "not_p_to_p_s", "emergency_return_s")


def write_table(rows: list[dict], path: str | Path) -> Path:
    """One row per sample: the operating point, every toleranced part, the metrics, the
    failures (empty when it passed). ``.parquet`` (pyarrow) or ``.csv``."""
    import pandas as pd
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    df = pd.DataFrame(rows)
    if path.suffix == ".parquet":
        df.to_parquet(path, index=False)
    elif path.suffix == ".csv":
        df.to_csv(path, index=False)
    else:
        raise ValueError(f"--out {path}: the table is written as .parquet or .csv")
    return path


def text(summary: dict, elapsed_s: float, workers: int) -> str:
    lines = [f"{summary['samples']} samples on {workers} worker(s) in {elapsed_s:.1f} s; "
             f"{summary['failed']} failed, {summary['failed_beyond_motor']} of them beyond the motor "
             f"(a stall current below the spring's need at the latch)"]
    for m, s in summary["metrics"].items():
        unit, k = ("ms", 1e3) if m.endswith("_s") else ("um", 1e6) if m.endswith("_m") else \
            ("%", 100.0) if m.endswith("overshoot") else ("A", 1.0) if m.endswith("_a") else \
            ("x", 1.0) if m.endswith("_margin") else ("degC", 1.0)
        lines.append(f"  {m:24s} p50 {s['p50'] * k:8.2f}  p95 {s['p95'] * k:8.2f}  p99 {s['p99'] * k:8.2f}  "
                     f"worst {s['max'] * k:8.2f} {unit}  (n {s['n']})")
    for m, w in summary["worst"].items():
        lines.append(f"  slowest {m}: {w[m] * 1e3:.1f} ms, sample {w['sample']} ({w['kind']}, {w['motor_set']}, "
                     f"{w['supply_v']:.1f} V, {w['ambient_c']:.0f} degC)")
    if summary["failures"]:
        lines.append("failures:")
        for f in summary["failures"][:20]:
            lines.append(f"  sample {f['sample']} ({f['kind']}, {f['motor_set']}, {f['supply_v']:.1f} V, "
                         f"{f['ambient_c']:.0f} degC): {f['failures']}")
        if len(summary["failures"]) > 20:
            lines.append(f"  ... and {len(summary['failures']) - 20} more (the table has them all)")
    return "\n".join(lines)


def plot(rows: list[dict], path: str | Path) -> Path:
    """Histograms of the four times, and where in supply x temperature the failures are."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5))
    for ax, m in zip(axes.flat, TIMES):
        v = [r[m] * 1e3 for r in rows if math.isfinite(r[m])]
        ax.hist(v, bins=40)
        ax.set_xlabel(f"{m.replace('_s', '')} (ms)")
        ax.set_ylabel("samples")
    ax = axes.flat[4]
    ok = [r for r in rows if not r["failures"]]
    bad = [r for r in rows if r["failures"]]
    ax.scatter([r["supply_v"] for r in ok], [r["ambient_c"] for r in ok], s=6, c="tab:green", label="passed")
    ax.scatter([r["supply_v"] for r in bad], [r["ambient_c"] for r in bad], s=14, c="tab:red", marker="x",
               label="failed")
    ax.set_xlabel("supply (V)")
    ax.set_ylabel("ambient (degC)")
    ax.legend(loc="best")
    ax.set_title("failures over the operating range")
    ax = axes.flat[5]
    v = [r["p_to_not_p_peak_a"] for r in rows if math.isfinite(r["p_to_not_p_peak_a"])]
    ax.hist(v, bins=40)
    ax.set_xlabel("P -> not-P peak current (A)")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


__all__ = ["METRICS", "TIMES", "plot", "text", "write_table"]
