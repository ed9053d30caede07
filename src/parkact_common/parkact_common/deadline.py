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

    Each missed period (a tick a period or more late, a period given up) is counted under its
    cause in ``missed_by``: what the loop says held it up (:meth:`LastStep.why_late`) or the
    tick itself when it ran that long; the ticks that catch up after a stall count under the
    stall's cause.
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
        self.missed_by: dict[str, int] = {}
        self._stall_cause = None  # the cause of the stall being caught up from
        self.max_lateness_s = 0.0
        self._hist = [0] * (int(self.HIST_MAX_S * 1e6) + 1)     # constant memory however long it runs

    def reset_stats(self) -> None:
        """Count from now on (after a warm-up: discovery and the first connections)."""
        self.ticks = self.late = self.lost = 0
        self.missed_by = {}
        self.max_lateness_s = 0.0
        self._hist = [0] * len(self._hist)

    def until_next(self) -> float:
        return self.next_s - self.clock()

    def lateness(self) -> float:
        """How long after the current deadline it is now, s (call it as a tick starts)."""
        return max(0.0, self.clock() - self.next_s)

    def done(self, lateness_s: float, cause: str = "unknown") -> None:
        """A tick that started ``lateness_s`` after the current deadline ran: on to the next.
        ``cause``: what held the tick up, if it was late (:meth:`LastStep.why_late`)."""
        self.ticks += 1
        self._hist[min(int(lateness_s * 1e6), len(self._hist) - 1)] += 1
        self.max_lateness_s = max(self.max_lateness_s, lateness_s)
        if lateness_s > self.period_s:
            self.late += 1
            if self._stall_cause is None:
                self._stall_cause = cause
            self._count(self._stall_cause, 1)
        else:
            self._stall_cause = None
        now = self.clock()
        tick_s = now - (self.next_s + lateness_s)
        self.next_s += self.period_s
        behind = now - self.next_s
        if behind > self.max_catch_up * self.period_s:
            # skip every deadline up to now: the next one is within a period from now
            lost = int(math.floor(behind / self.period_s + 1e-9)) + 1
            self.lost += lost
            self.next_s += lost * self.period_s
            self._count("tick" if tick_s > 0.5 * behind else (self._stall_cause or cause), lost)
            self._stall_cause = None

    def run(self, tick, step: LastStep) -> None:
        """Run ``tick(lateness_s)`` for the current deadline (it has come), timed as the loop's
        step ``tick``; a late one is counted under what ``step`` says held it up."""
        late_s = self.lateness()
        cause = step.why_late(late_s)
        t0 = step.clock()
        tick(late_s)
        self.done(late_s, cause)
        step.done("tick", t0)

    def _count(self, cause: str, n: int) -> None:
        self.missed_by[cause] = self.missed_by.get(cause, 0) + n

    def percentile_s(self, q: float) -> float:
        """The ``q``-th percentile of the ticks' lateness (1 us resolution), s."""
        target = q / 100.0 * self.ticks
        seen = 0
        for us, n in enumerate(self._hist):
            seen += n
            if n and seen >= target:
                return us * 1e-6
        return 0.0

    def figures(self) -> dict:
        """What :meth:`summary` says, as numbers (s and counts): ``ticks``, ``p50_s``, ``p99_s``,
        ``max_s``, ``late``, ``lost``, ``missed`` (late + lost), ``missed_by_cause``."""
        return {"ticks": self.ticks, "p50_s": self.percentile_s(50), "p99_s": self.percentile_s(99),
                "max_s": self.max_lateness_s, "late": self.late, "lost": self.lost, "missed": self.late + self.lost,
                "missed_by_cause": dict(self.missed_by)}

    def summary(self) -> str:
        return (f"{self.ticks} ticks, lateness p50 {self.percentile_s(50) * 1e6:.0f} us, "
                f"p99 {self.percentile_s(99) * 1e6:.0f} us, max {self.max_lateness_s * 1e6:.0f} us; "
                f"{self.late} ticks a period or more late, {self.lost} periods lost"
                + ("; missed by cause: " + ", ".join(f"{k} {n}" for k, n in sorted(self.missed_by.items(),
                                                                                 key=lambda kv: -kv[1]))
                   if self.missed_by else ""))


class LastStep:
    """The deadline loop's last step and how long it took: why the next tick started late.

    The loop names each step as it ends (``tick``, ``wake-up`` for a rest, ``executor``,
    ``take`` for taking messages). A step that took at least half of a tick's lateness held it
    up; when none did, the loop's thread was off the CPU between its steps (``preempted``: by
    another task, by an interrupt, or the host took the vCPU away).
    """

    def __init__(self, clock=time.perf_counter):
        self.clock = clock
        self.name = "start"
        self.took_s = 0.0

    def done(self, name: str, started_s: float) -> None:
        """The step ``name``, begun at ``started_s`` (``clock()``), has ended."""
        self.name, self.took_s = name, self.clock() - started_s

    def polled(self) -> None:
        """The loop only polled the clock since the last step: nothing of its own can have held
        a tick up."""
        self.name, self.took_s = "poll", 0.0

    def why_late(self, lateness_s: float) -> str:
        return self.name if 0.0 < lateness_s <= 2.0 * self.took_s else "preempted"


class Rest:
    """How a deadline loop spends the time between its ticks: when to block, and how long.

    Under SCHED_FIFO (``rest_s`` given) the loop polls and blocks only ``rest_s`` once a
    period. A blocked vCPU on this machine kind halts (cpuidle haltpoll with
    ``guest_halt_poll_ns`` 0) and is woken up to several ms late; but it must block at all: the
    kernel throttles a real-time task busy more than 95 % of the time (``sched_rt_runtime_us``)
    for ~50 ms. Under the normal scheduler (``rest_s`` None) polling would only get it
    preempted: it blocks until ``spin_s`` before the deadline and polls that last stretch
    (a sleep is good to ~0.1 ms only).
    """

    def __init__(self, rest_s: float | None, spin_s: float = 2e-4):
        self.rest_s = rest_s
        self.spin_s = spin_s
        self._rested = False

    def ticked(self) -> None:
        """A tick ran: a new period to rest in."""
        self._rested = False

    def block_s(self, until_s: float) -> float:
        """How long to block now, ``until_s`` before the next deadline (0: poll on)."""
        if self.rest_s is not None:
            if not self._rested and until_s > self.rest_s + self.spin_s:
                self._rested = True
                return self.rest_s
            return 0.0
        return until_s - self.spin_s if until_s > self.spin_s else 0.0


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
