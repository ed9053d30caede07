"""One BLAS thread per parkact process.

numpy's and scipy's OpenBLAS each start a worker per core, and a worker spins for up to ~0.1 s
after each call before it sleeps. parkact's matrices are small (the plant's 3 x 3 ``expm``, an
identification's Jacobian of a few thousand rows by six), so threads buy nothing and cost two
ways: raised to SCHED_FIFO with a real-time plant, a spinning worker took the other core from
the controller for 100 ms a shift; and beside a real-time stack, whose plant holds one of two
cores under SCHED_FIFO, a worker left on that core holds every call up until it is scheduled
(``parkact bench identify``: 144 s with two threads, 32 s with one; quiet, 19.1 s and 16.4 s).
"""
from __future__ import annotations

import os

#: the thread-count variables of OpenBLAS, OpenMP and MKL
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread() -> None:
    """Limit BLAS to one thread in this process and the ones it starts: the environment for the
    libraries loaded from now on (and for child processes), ``threadpoolctl`` for those already
    loaded. A count already set in the environment wins."""
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    try:
        limit = max(1, int(os.environ["OPENBLAS_NUM_THREADS"]))
    except ValueError:
        limit = 1
    from threadpoolctl import threadpool_limits
    threadpool_limits(limits=limit)
