"""A child process that dies with the command that started it (no ROS here).

A command that starts processes stops them itself when it is stopped (SIGINT, SIGTERM, SIGHUP);
one killed with SIGKILL cannot, so its children ask the kernel to kill them when it ends.
The command starts each child with :func:`child_env`; the child calls :func:`die_with_parent`
first thing. A process started by hand from a shell has no such parent and is left alone.
"""
from __future__ import annotations

import os
import signal

#: the environment variable naming the process a child dies with
PARENT_ENV = "PARKACT_PARENT_PID"


def child_env(base: dict | None = None, **extra: str) -> dict:
    """``base`` (default: this process's environment) and ``extra``, with :data:`PARENT_ENV`
    naming this process: a child started with it and calling :func:`die_with_parent` ends with
    this process, however this process ends."""
    return {**(os.environ if base is None else base), **extra, PARENT_ENV: str(os.getpid())}


def die_with_parent() -> None:
    """Ask for SIGKILL when the process :data:`PARENT_ENV` names ends (Linux prctl
    PR_SET_PDEATHSIG); no-op without it or off Linux.

    SIGKILL, not SIGTERM: a parent that stops normally stops its children itself (SIGINT, then
    SIGKILL after a grace time); one that was killed leaves nobody to wait for a child stuck on its
    way out (seen once: a plant whose main thread hung on a futex never ran its SIGTERM handler).
    The kernel's notion of the parent is the thread that forked: the commands here start their
    children from their main thread."""
    import ctypes
    want = os.environ.get(PARENT_ENV)
    if not want:
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)                       # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if str(os.getppid()) != want:                         # the parent ended before the prctl
        os.kill(os.getpid(), signal.SIGKILL)
