"""``parkact sweep``: the operating range and part spread, Monte-Carlo and corners, on Dask."""
from __future__ import annotations

import json
import sys
import time


def add_parsers(sub) -> None:
    p = sub.add_parser("sweep", help="Monte-Carlo and corner cases over supply, temperature and part tolerances "
                                     "(closed-loop core, on a Dask cluster)")
    p.add_argument("--samples", type=int, default=200, help="Monte-Carlo samples (0: corners only)")
    p.add_argument("--corners", action="store_true",
                   help="also every corner of supply x temperature x motor set, and the nominal points")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing dask.distributed scheduler (tcp://HOST:8786); "
                   "default: a local cluster on all cores")
    p.add_argument("--workers", type=int, default=0, help="local cluster: worker processes (default: one per core)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--spec", help="tolerances and operating range (default config/tolerances.yaml)")
    p.add_argument("--out", help="the table, one row per sample: FILE.parquet or FILE.csv")
    p.add_argument("--plot", metavar="PNG", help="histograms of the times and the failures over supply x temperature")
    p.add_argument("--json", action="store_true", help="the summary as one JSON line")
    p.set_defaults(func=cmd_sweep)


def _bar(total: int):
    """A progress bar on stderr when it is a terminal (tqdm), else nothing."""
    if not sys.stderr.isatty():
        return None, lambda: None
    from tqdm import tqdm
    bar = tqdm(total=total, unit="sample", file=sys.stderr)

    def progress(done, _total):
        bar.update(done - bar.n)
    return progress, bar.close


def cmd_sweep(args) -> int:
    from parkact_common.params_io import ParameterError
    from parkact_sim import sweep
    from parkact_sim.sweep_cluster import cores, dask_client
    from parkact_sim.sweep_output import plot, text, write_table

    if not 0 <= args.samples <= 10_000_000 or args.workers < 0:
        print("parkact sweep: --samples in [0, 1e7], --workers >= 0", file=sys.stderr)
        return 2
    if args.out and not args.out.endswith((".parquet", ".csv")):
        print(f"parkact sweep: --out {args.out}: write the table as .parquet or .csv", file=sys.stderr)
        return 2
    try:
        spec = sweep.load_spec(args.spec)
        samples = sweep.monte_carlo(spec, args.samples, args.seed)
        if args.corners:
            samples += sweep.corners(spec, start=len(samples))
    except ParameterError as exc:
        print(f"parkact sweep: {exc}", file=sys.stderr)
        return 2
    if not samples:
        print("parkact sweep: nothing to run (--samples 0 without --corners)", file=sys.stderr)
        return 2
    progress, close = _bar(len(samples))
    t0 = time.perf_counter()
    try:
        with dask_client(args.scheduler, args.workers or None) as client:
            workers = len(client.scheduler_info()["workers"])
            rows = sweep.run(samples, spec, client, progress=progress)
    except OSError as exc:
        print(f"parkact sweep: cannot reach the scheduler {args.scheduler}: {exc}", file=sys.stderr)
        return 2
    finally:
        close()
    elapsed = time.perf_counter() - t0
    summary = sweep.summarize(rows, spec)
    summary.update(elapsed_s=elapsed, workers=workers, samples_per_s=len(rows) / elapsed)
    if args.out:
        summary["table"] = str(write_table(rows, args.out))
    if args.plot:
        summary["plot"] = str(plot(rows, args.plot))
    if args.json:
        print(json.dumps(summary, default=float))
    else:
        print(text(summary, elapsed, workers))
        for key in ("table", "plot"):
            if key in summary:
                print(f"{key}: {summary[key]}")
        print(f"({cores()} cores here; {workers} worker(s))")
    return 1 if summary["failed"] else 0
