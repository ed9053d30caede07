"""Absolute deadlines for a periodic loop, and real-time scheduling for it (no ROS here).

An rclpy timer fires from the executor after whatever else it is doing, and a late tick is
simply dropped: at 1 kHz it misses 0.3-1 % of its periods and its p99 error is ~0.6 ms on a
busy 2-core machine. A loop that owns its thread instead waits for the next hot message or
the next deadline, whichever comes first, and ticks on the deadline itself. (A tick thread
beside the executor's does worse: whichever thread holds the GIL may be preempted, and the
other then waits for a whole scheduler slice.)
"""
from __future__ import annotations

import math
import os
import time


class Deadlines:
    """The deadlines ``t0 + k * period_s``; late ones are caught up, up to ``max_catch_up``
    periods, beyond which the count starts afresh from now (the periods given up are ``lost``).
    """

    #: lateness histogram: 1 us bins up to this, then one overflow bin
    HIST_MAX_S = 0.02

    def __init__(self, period_s: float, max_catch_up: int = 5, clock=time.perf_counter):
        if not period_s > 0.0:
            raise ValueError("period_s must be > 0")
        self.period_s = period_s
        self.max_catch_up = max_catch_up
        self.clock = clock
        self.next_s = clock() + period_s
        self.ticks = 0
        self.late = 0            # ticks started more than a whole period after their deadline
        self.lost = 0
        self.max_lateness_s = 0.0
        self._hist = [0] * (int(self.HIST_MAX_S * 1e6) + 1)     # constant memory however long it runs

    def reset_stats(self) -> None:
        """Count from now on (after a warm-up: discovery and the first connections)."""
        self.ticks = self.late = self.lost = 0
        self.max_lateness_s = 0.0
        self._hist = [0] * len(self._hist)

    def until_next(self) -> float:
        return self.next_s - self.clock()

    def lateness(self) -> float:
        """How long after the current deadline it is now, s (call it as a tick starts)."""
        return max(0.0, self.clock() - self.next_s)

    def done(self, lateness_s: float) -> None:
        """A tick that started ``lateness_s`` after the current deadline ran: on to the next."""
        self.ticks += 1
        self._hist[min(int(lateness_s * 1e6), len(self._hist) - 1)] += 1
        self.max_lateness_s = max(self.max_lateness_s, lateness_s)
        if lateness_s > self.period_s:
            self.late += 1
        now = self.clock()
        self.next_s += self.period_s
        behind = now - self.next_s
        if behind > self.max_catch_up * self.period_s:
            # skip every deadline up to now: the next one is within a period from now
            lost = int(math.floor(behind / self.period_s + 1e-9)) + 1
            self.lost += lost
            self.next_s += lost * self.period_s

    def percentile_s(self, q: float) -> float:
        """The ``q``-th percentile of the ticks' lateness (1 us resolution), s."""
        target = q / 100.0 * self.ticks
        seen = 0
        for us, n in enumerate(self._hist):
            seen += n
            if n and seen >= target:
                return us * 1e-6
        return 0.0

    def summary(self) -> str:
        return (f"{self.ticks} ticks, lateness p50 {self.percentile_s(50) * 1e6:.0f} us, "
                f"p99 {self.percentile_s(99) * 1e6:.0f} us, max {self.max_lateness_s * 1e6:.0f} us; "
                f"{self.late} ticks a period or more late, {self.lost} periods lost")


def set_fifo_priority(priority: int) -> str:
    """SCHED_FIFO at ``priority`` for every thread of this process (as ros2_control does for
    its loop): other processes then cannot preempt it, nor the middleware's threads the loop
    waits on (a DDS thread at normal priority holding a lock the loop needs would stall it for
    a scheduler slice). Returns what was done, or why not."""
    if priority <= 0:
        return "normal priority"
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        tids = [0]
    try:
        for tid in tids:
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            except ProcessLookupError:
                pass                                  # a thread that just ended
        return f"SCHED_FIFO priority {priority}, {len(tids)} threads"
    except (PermissionError, OSError, AttributeError) as exc:
        return f"normal priority (SCHED_FIFO not permitted: {exc})"
