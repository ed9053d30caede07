"""The spin of a node with a hot path: wait on its hot subscriptions alone, take their messages
directly, let the executor run now and then for the rest.

rclpy's executor builds a wait set of every entity of the node on each call (the node's
parameter and lifecycle services, its timers, its other subscriptions), then dispatches one
message through a coroutine: at 1 kHz that was most of a lockstep period (measured: the
lockstep demo ran at 1.1x real time through ``spin_once``, 2.3-2.8x this way). Public rclpy
has no wait set of chosen entities nor a take without the executor, so this module is the one
place that uses rclpy's C extension (``rclpy.impl.implementation_singleton``): its
``WaitSet`` and a subscription handle's ``take_message``. ``tests/test_hot_path.py`` checks
those calls exist with the signatures used here, so an rclpy that changes them fails loudly
there rather than in a running loop.
"""
from __future__ import annotations

import contextlib
import time

from rclpy.event_handler import QoSSubscriptionEventType
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from parkact_common.deadline import Deadlines, LastStep, Rest

#: the private rclpy names this module relies on (checked by the tests)
PRIVATE_API = ("WaitSet", "WaitSet.clear_entities", "WaitSet.add_subscription", "WaitSet.wait",
               "Subscription.take_message", "EventHandle.take_event")


def drain(subscriptions, bounded: bool = True, handle=None) -> int:
    """Take and handle the queued messages of ``subscriptions`` directly (no executor).

    ``bounded``: at most as many of each subscription as its queue holds (its QoS depth), the
    rest in the next round. Taken until none was left, messages arriving as fast as they are
    handled keep the round on the first subscription for good: no other topic taken, no step,
    no timer run (a watchdog, a status). (Suspected, not shown, in a real-time controller that
    published nothing for 27 s, alive, beside a second real-time stack on 2 cores.)
    ``handle``: called as ``handle(msg, info)`` instead of each subscription's callback.
    """
    n = 0
    for sub in subscriptions:
        qos = getattr(sub, "qos_profile", None)
        left = max(1, int(qos.depth)) if bounded and qos is not None else -1
        with sub.handle:
            while left != 0:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                if handle is None:
                    sub.callback(taken[0])
                else:
                    handle(*taken)
                n += 1
                left -= 1
    return n


def take_queued(subscription, handle) -> int:
    """Take every message queued on ``subscription`` now, oldest first, and hand each to
    ``handle(msg, info)`` with its message info (``received_timestamp``: when the middleware
    received it, ns on the system clock). For a node that must judge one message on the newest
    of another topic: the executor takes one message of each ready subscription per round."""
    return drain([subscription], bounded=False, handle=handle)


def arrival_s(info, now_s: float | None = None, now_wall_ns: int | None = None) -> float:
    """When the middleware received a message, on ``time.monotonic()``'s clock (s).

    rmw stamps ``received_timestamp`` on the system clock as the sample arrives, before the node
    takes it: a node that was descheduled takes a sample late, and this is its arrival, not the
    take. Without a stamp (0: an rmw that does not fill it), or stamped in the future (the system
    clock stepped), the arrival is now.
    """
    now_s = time.monotonic() if now_s is None else now_s
    received_ns = int(info.get("received_timestamp", 0)) if info else 0
    if received_ns <= 0:
        return now_s
    lag_ns = (time.time_ns() if now_wall_ns is None else now_wall_ns) - received_ns
    return now_s - max(0, lag_ns) * 1e-9


def message_lost_total(subscription) -> int | None:
    """The middleware's count of samples ``subscription`` lost (its MESSAGE_LOST status), read
    now, without the executor; None for a subscription created without a ``message_lost`` callback.

    rclpy hands the count over only through that callback, which the executor runs after its
    wait set names the event ready. A node taking its messages directly runs the executor
    seldom while a backlog lasts. So a count read only in the callback can be stale when the
    node stops. (A recorder starved beside a real-time stack wrote 7.6k samples missing by
    their stamps and 0 lost in DDS. This is a suspected cause, not a proven one.) Reading the
    status does not stop the callback's later report: each reports the running total.
    """
    for handler in getattr(subscription, "event_handlers", ()):
        if handler.event_type == QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST:
            event = handler._EventHandler__event        # (rclpy keeps the rmw event handle private)
            with event:
                return int(event.take_event().total_count)
    return None


class HotPath:
    """How a node with a hot path is spun (see the module's docstring).

    Parameters
    ----------
    node : rclpy.node.Node
        The node (its context is waited on).
    housekeeping_s : float
        The executor runs, without waiting, at least this often while hot messages flow
        (services, timers, other subscriptions), and after each idle wait.
    rest_s : float or None
        Periodic loops only: under SCHED_FIFO the loop polls and blocks this long once a period
        (:class:`parkact_common.deadline.Rest`); None blocks until just before each deadline.
    final_approach_s : float
        Periodic loops only: within this long of a deadline the loop polls the clock alone, then
        ticks (0: it takes hot messages up to the deadline itself).

    A node puts its hot subscriptions in ``subscriptions``; a node that ticks on absolute
    deadlines (the real-time plant) sets ``periodic = (Deadlines, tick)``: ``tick(lateness_s)``
    runs in the same thread on each deadline. Both may change as the node changes state.
    """

    def __init__(self, node, housekeeping_s: float = 0.01, rest_s: float | None = None,
                 asleep_after_s: float = 0.1, idle_wait_s: float = 0.01, executor_budget_s: float = 8e-4,
                 spin_s: float = 2e-4, periodic_housekeeping_s: float = 0.01, final_approach_s: float = 0.0):
        self.node = node
        self.subscriptions: list = []
        self.periodic: tuple[Deadlines, object] | None = None
        self.housekeeping_s = housekeeping_s
        self.periodic_housekeeping_s = periodic_housekeeping_s
        self.rest = Rest(rest_s, spin_s)
        self.step = LastStep()
        self.executor_budget_s = executor_budget_s      # periodic: run the executor only with this much left
        self.final_approach_s = final_approach_s
        self.asleep_after_s = asleep_after_s
        self.idle_wait_s = idle_wait_s
        self._ws = None
        self._n = -1
        self._last_spin = 0.0
        self._last_hot = 0.0

    def close(self) -> None:
        """Drop the wait set while its context lives: it holds the hot subscriptions' handles,
        and one left to the interpreter's exit is finalised after ``rclpy.shutdown``. (Done while
        chasing a real-time controller that, beside busy processes, aborted at exit with a corrupt
        heap, "malloc_consolidate(): unaligned fastbin chunk", or hung; not shown to be its cause.)"""
        self._ws = None
        self._n = -1

    def set_rest(self, rest_s: float | None) -> None:
        self.rest = Rest(rest_s, self.rest.spin_s)

    def spin(self, executor) -> None:
        """One round: take hot messages (or tick), wait a little, let the executor run."""
        if self.periodic is not None:
            self._periodic(executor, self.subscriptions, *self.periodic)
            return
        hot = self.subscriptions
        if not hot:
            executor.spin_once(timeout_sec=self.idle_wait_s)
            return
        n = drain(hot)
        if n == 0:
            # idle for a while: wait longer (timers and services then run up to idle_wait_s late)
            idle = time.monotonic() - self._last_hot > self.asleep_after_s
            self._wait(hot, self.idle_wait_s if idle else self.housekeeping_s)
            n = drain(hot)
        now = time.monotonic()
        if n:
            self._last_hot = now
        if n == 0 or now - self._last_spin >= self.housekeeping_s:
            executor.spin_once(timeout_sec=0.0)
            self._last_spin = now

    def _periodic(self, executor, hot, deadlines: Deadlines, tick):
        """Between ticks: take hot messages and, when a period has room for it, let the executor
        run; block as :class:`parkact_common.deadline.Rest` says. Each step is timed
        (:class:`parkact_common.deadline.LastStep`): a late tick is counted under what held it up."""
        step, clock = self.step, self.step.clock
        until = deadlines.until_next()
        if until <= self.final_approach_s:
            # an empty take of one subscription costs ~14 us on a loaded 2-core machine (the
            # clock 0.5 us): taking messages up to the deadline started ticks up to that late,
            # while a loop polling the clock alone (the bench's floor) starts within ~3 us
            while deadlines.until_next() > 0.0:
                pass
            deadlines.run(tick, step)
            self.rest.ticked()
            return
        t0 = clock()
        if drain(hot):
            step.done("take", t0)
        else:
            step.polled()                     # (a stall in an empty take is the thread off the CPU)
        now = time.monotonic()
        # the executor (services, timers) costs ~0.3-0.6 ms a call here: only right after a
        # tick, and only every periodic_housekeeping_s
        if until > self.executor_budget_s and now - self._last_spin >= self.periodic_housekeeping_s:
            t0 = clock()
            executor.spin_once(timeout_sec=0.0)
            step.done("executor", t0)
            self._last_spin = now
            until = deadlines.until_next()
        block_s = self.rest.block_s(until)
        if block_s > 0.0:
            t0 = clock()
            self._wait(hot, block_s)
            step.done("wake-up", t0)

    def _wait(self, hot, timeout_s: float):
        ctx = self.node.context
        if not hot:
            time.sleep(timeout_s)
            return
        with contextlib.ExitStack() as stack:
            stack.enter_context(ctx.handle)
            for sub in hot:
                stack.enter_context(sub.handle)
            if self._ws is None or self._n != len(hot):
                self._ws = _rclpy.WaitSet(len(hot), 0, 0, 0, 0, 0, ctx.handle)
                self._n = len(hot)
            self._ws.clear_entities()
            for sub in hot:
                self._ws.add_subscription(sub.handle)
            self._ws.wait(int(timeout_s * 1e9))
