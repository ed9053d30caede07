"""Busy processes that load the cores, for runs that must hold on a busy machine (no ROS here).

CI machines and a developer's laptop are shared: a soak or a recording benchmark measured on
an idle machine says little. ``busy(n, fifo_priority)`` starts ``n`` processes that spin; the
first runs under ``SCHED_FIFO`` at ``fifo_priority`` where the kernel permits it (as a
real-time stack's plant does: a normal process then shares only what the kernel's real-time
throttling leaves), the others under the normal scheduler.
"""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys

from .parent import child_env

_SPIN = ("import os, sys\n"
         "from parkact_common.parent import die_with_parent\n"
         "die_with_parent()\n"
         "prio = int(sys.argv[1])\n"
         "note = 'normal'\n"
         "if prio:\n"
         "    try:\n"
         "        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))\n"
         "        note = f'SCHED_FIFO {prio}'\n"
         "    except (PermissionError, OSError) as exc:\n"
         "        note = f'normal (SCHED_FIFO refused: {exc.strerror})'\n"
         "print(note, flush=True)\n"
         "while True:\n"
         "    pass\n")


@contextlib.contextmanager
def busy(n: int, fifo_priority: int = 0):
    """Yield the list of the busy processes' scheduling notes; they are killed on exit."""
    procs = []
    try:
        for k in range(max(0, n)):
            procs.append(subprocess.Popen([sys.executable, "-c", _SPIN, str(fifo_priority if k == 0 else 0)],
                                          stdout=subprocess.PIPE, text=True, start_new_session=True,
                                          env=child_env()))
        yield [p.stdout.readline().strip() for p in procs]
    finally:
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(5)
            p.stdout.close()
