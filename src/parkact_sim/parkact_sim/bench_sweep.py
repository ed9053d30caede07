"""``parkact bench sweep``: how fast the operating-range sweep runs, and how it scales on Dask.

Figures, each beside its yardstick from the same run:

- ``shifts_per_s_per_core``: closed-loop moves (spring loading and the two shifts of each
  sample) per second in this process, no Dask;
- ``worker_scaling``: the same samples on a local cluster of 2 workers against 1 worker
  (target >= 1.7 on 2 cores; the yardstick is the cores this process may use), and
  ``two_workers_vs_in_process``: 2 workers against one plain process (Dask's cost included);
- ``sweep_10k_s``: a 10 000-sample sweep on all cores (``--full``), or its estimate from the
  2-worker rate (``sweep_10k_s_estimate``).
"""
from __future__ import annotations

import json
import time

MOVES_PER_SAMPLE = 3     # spring loading, P -> not-P, not-P -> P (the emergency return rides along)


def _timed_cluster(samples, spec, workers: int) -> float:
    from .sweep import corners, evaluate, run
    from .sweep_cluster import dask_client
    with dask_client(workers=workers) as client:
        client.wait_for_workers(workers)
        client.run(evaluate, corners(spec)[0], spec)     # every worker: imports, JIT, caches (the nominal's full path)
        t0 = time.perf_counter()
        run(samples, spec, client, batch=2)
        return time.perf_counter() - t0


def bench_sweep(as_json: bool, n_samples: int = 48, full: bool = False) -> int:
    from .sweep import corners, evaluate, load_spec, monte_carlo
    from .sweep_cluster import cores

    spec = load_spec()
    samples = monte_carlo(spec, n_samples, seed=7)
    evaluate(corners(spec)[0], spec)                               # JIT and caches, not timed
    t0 = time.perf_counter()
    local = samples[: max(4, n_samples // 4)]
    for s in local:
        evaluate(s, spec)
    one_core_s = time.perf_counter() - t0
    f = {"cores": cores(), "samples": n_samples,
         "shifts_per_s_per_core": MOVES_PER_SAMPLE * len(local) / one_core_s,
         "samples_per_s_in_process": len(local) / one_core_s}
    t1 = _timed_cluster(samples, spec, 1)
    t2 = _timed_cluster(samples, spec, 2)
    f.update(one_worker_s=t1, two_workers_s=t2, worker_scaling=t1 / t2,
             worker_scaling_yardstick=min(2, f["cores"]), worker_scaling_target=1.7,
             dask_overhead_frac=1.0 - (len(samples) / t1) / f["samples_per_s_in_process"],
             # the stricter yardstick: 2 workers against this process alone, no Dask at all
             two_workers_vs_in_process=(len(samples) / t2) / f["samples_per_s_in_process"])
    f["sweep_10k_s_estimate"] = 10_000 / (len(samples) / t2) * 2 / max(2, f["cores"])
    if full:
        from .sweep import run
        from .sweep_cluster import dask_client
        big = monte_carlo(spec, 10_000, seed=8)
        t0 = time.perf_counter()
        with dask_client() as client:
            run(big, spec, client, batch=8)
        f["sweep_10k_s"] = time.perf_counter() - t0
    if as_json:
        print(json.dumps(f))
    else:
        print(f"closed-loop moves per second per core: {f['shifts_per_s_per_core']:.1f} "
              f"({f['samples_per_s_in_process']:.2f} samples/s in one process)")
        print(f"{n_samples} samples on Dask: 1 worker {t1:.1f} s, 2 workers {t2:.1f} s: scaling {f['worker_scaling']:.2f}x "
              f"(yardstick {f['worker_scaling_yardstick']} cores, target 1.7); Dask overhead on 1 worker "
              f"{f['dask_overhead_frac'] * 100:.0f} %; 2 workers against one process without Dask "
              f"{f['two_workers_vs_in_process']:.2f}x")
        if full:
            print(f"10 000 samples on all {f['cores']} cores: {f['sweep_10k_s']:.0f} s")
        else:
            print(f"10 000 samples on all {f['cores']} cores: about {f['sweep_10k_s_estimate']:.0f} s "
                  f"(estimated from the 2-worker rate; --full runs it)")
    return 0
