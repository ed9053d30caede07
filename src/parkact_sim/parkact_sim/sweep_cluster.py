"""Where a sweep runs: a ``dask.distributed`` cluster of its own on this machine's cores, or
an existing one (``tcp://HOST:8786``: ``dask scheduler`` there, ``dask worker`` on each machine,
each with this project installed), so a 10^6-sample study is the same command on many machines.
"""
from __future__ import annotations

import contextlib
import os


def cores() -> int:
    """The cores this process may use (the affinity mask, not the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None):
    """A ``Client``: on ``scheduler`` if given, else on a local cluster of ``workers`` single-
    threaded worker processes (default: one per core; the closed loop is pure Python and
    holds the GIL, so threads would not help). The local cluster is closed on exit."""
    from dask.distributed import Client, LocalCluster
    if scheduler:
        client = Client(scheduler, timeout="10s")
        try:
            yield client
        finally:
            client.close()
        return
    cluster = LocalCluster(n_workers=workers or cores(), threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=40)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()
