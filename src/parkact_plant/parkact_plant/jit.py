"""Optional numba JIT for the physics kernel.

The kernel is plain Python; with numba installed it is compiled (and cached on disk), which
makes the substep loop ~100x faster. ``PARKACT_NO_JIT=1`` runs the very same code in the
interpreter (for debugging, coverage, or a machine without numba).
"""
import os

try:
    if os.environ.get("PARKACT_NO_JIT", "") not in ("", "0"):
        raise ImportError("disabled by PARKACT_NO_JIT")
    import numba

    ENABLED = True

    def njit(func):
        # numpy error model: no ZeroDivisionError checks in the hot loop (the divisors are
        # validated parameters); no fastmath, so the arithmetic stays IEEE and reproducible
        return numba.njit(cache=True, nogil=True, error_model="numpy")(func)

except ImportError:  # pragma: no cover - exercised only without numba
    ENABLED = False

    def njit(func):
        return func
