"""ROS plumbing shared by the nodes: QoS per topic, parameter binding, stamps, diagnostics.

QoS (documented per topic in the README):
- control loop (motor_command, position, current): RELIABLE, VOLATILE; readers KEEP_LAST 1 (only
  the newest sample matters), writers KEEP_LAST 10 (a recorder lagging a moment loses nothing);
- status and gear requests/commands: RELIABLE, KEEP_LAST 10, TRANSIENT_LOCAL for status so a
  late joiner (the selector, the CLI) gets the current state at once;
- ground truth (joint_states, plant/state): RELIABLE, KEEP_LAST 1000 (a recorder that falls
  behind for a moment loses nothing);
- /diagnostics: the ROS default (RELIABLE, KEEP_LAST 10).
"""
from __future__ import annotations

import contextlib
import time

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .deadline import LastStep, Rest

CONTROL_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1,
                         durability=DurabilityPolicy.VOLATILE)
# the writers of the control topics keep 10: a reader that lags a moment (a recorder) still gets
# every sample, while the loop's own readers (CONTROL_QOS, depth 1) only ever see the newest
CONTROL_PUB_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10,
                             durability=DurabilityPolicy.VOLATILE)
STATUS_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
REQUEST_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10,
                         durability=DurabilityPolicy.VOLATILE)
TRUTH_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1000)
# /clock: a reliable writer matches best-effort readers (rclpy's time source) and reliable ones
# (a recorder, which then loses no tick)
CLOCK_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10)


def stamp_to_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def s_to_sec_nanosec(t_s: float) -> tuple[int, int]:
    """``t_s`` as a stamp's (sec, nanosec), to the nearest ns."""
    return divmod(int(round(t_s * 1e9)), 1_000_000_000)


def s_to_stamp(t_s: float, msg_stamp):
    msg_stamp.sec, msg_stamp.nanosec = s_to_sec_nanosec(t_s)
    return msg_stamp


def declare_nested(node, params: dict, prefix: str = "") -> None:
    """Declare every nested parameter (``a.b.c``) with its file value as default."""
    from .params_io import flatten
    for name, value in flatten(params).items():
        if not node.has_parameter(prefix + name):
            node.declare_parameter(prefix + name, value)


def read_nested(node, names) -> dict:
    """The current values of the declared parameters, as a nested dict."""
    from .params_io import unflatten
    return unflatten({n: node.get_parameter(n).value for n in names})


def diagnostics(node, name: str, level: int, message: str, values, hardware_id: str = ""):
    """A one-status ``DiagnosticArray`` stamped now; ``values`` are (key, value) pairs."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    arr = DiagnosticArray()
    arr.header.stamp = node.get_clock().now().to_msg()
    status = DiagnosticStatus(name=name, level=level, message=message, hardware_id=hardware_id)
    status.values = [KeyValue(key=k, value=str(v)) for k, v in values]
    arr.status = [status]
    return arr


# Fast DDS drops a service response when the client's response reader is not yet matched on
# the server's side ("failed to send response (timeout)"); right after discovery on a loaded
# machine that happens, so a call with no answer after this long is sent again
SERVICE_RETRY_S = 1.0


def call_service(client, request, spin_once, timeout_s: float, retry_s: float = SERVICE_RETRY_S):
    """Call ``client`` and wait for its answer, sending the request again after ``retry_s``
    without one (see ``SERVICE_RETRY_S``): only for idempotent services.

    ``spin_once(timeout_s)`` spins the caller's node. Returns the response, or None when none
    came within ``timeout_s``.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if not client.service_is_ready():
            spin_once(0.02)
            continue
        fut = client.call_async(request)
        resend_at = min(deadline, time.monotonic() + retry_s)
        while not fut.done() and time.monotonic() < resend_at:
            spin_once(0.02)
        if fut.done():
            return fut.result()
        client.remove_pending_request(fut)
    return None


def drain(subscriptions) -> int:
    """Take and handle every queued message of ``subscriptions`` directly: rclpy's executor
    dispatches one message per wake-up through a coroutine, the main cost of a 1 kHz loop.
    A node lists the subscriptions of its hot path in ``drained_subscriptions``."""
    n = 0
    for sub in subscriptions:
        with sub.handle:
            while True:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                sub.callback(taken[0])
                n += 1
    return n


class HotPath:
    """The spin of a node with a hot path (``drained_subscriptions``): wait on those alone.

    rclpy's executor builds a wait set of every entity of the node on each call (the node's
    parameter services, its timers, its other subscriptions), then dispatches one message
    through a coroutine: at 1 kHz that is most of a lockstep period. Here one small wait set
    holds the hot subscriptions; their messages are taken directly (:func:`drain`); the
    executor runs, without waiting, every ``housekeeping_s`` for the rest (services, timers,
    other subscriptions), and after each idle wait. A node with ``periodic = (Deadlines,
    tick)`` (the real-time plant) ticks on absolute deadlines in the same thread (see
    ``deadline.py``); ``tick(lateness_s)`` learns how late after its deadline it runs.
    """

    def __init__(self, node, housekeeping_s: float = 0.002, asleep_after_s: float = 0.1, idle_wait_s: float = 0.01,
                 executor_budget_s: float = 8e-4, spin_s: float = 2e-4, periodic_housekeeping_s: float = 0.01):
        self.node = node
        # a node may set its own (``node.housekeeping_s`` of its parameters)
        housekeeping_s = float(getattr(node, "housekeeping_s", housekeeping_s))
        self.periodic_housekeeping_s = periodic_housekeeping_s
        rest_s = getattr(node, "realtime_rest_s", None)
        self.rest = Rest(None if rest_s is None else float(rest_s), spin_s)
        self.step = LastStep()
        self.executor_budget_s = executor_budget_s      # periodic: run the executor only with this much left
        self.housekeeping_s = housekeeping_s
        self.asleep_after_s = asleep_after_s
        self.idle_wait_s = idle_wait_s
        self._ws = None
        self._n = -1
        self._last_spin = 0.0
        self._last_hot = 0.0

    def spin(self, executor) -> bool:
        """One round; False when the node has no hot path (spin it the usual way)."""
        hot = list(getattr(self.node, "drained_subscriptions", ()))   # read each time: it may grow
        periodic = getattr(self.node, "periodic", None)                # (Deadlines, tick)
        if periodic is not None:
            self._periodic(executor, hot, *periodic)
            return True
        if not hot:
            return False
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
        return True

    def _periodic(self, executor, hot, deadlines, tick):
        """A node that ticks on deadlines (the real-time plant): between ticks it takes hot
        messages and, when a period has room for it, lets the executor run; it blocks on the hot
        subscriptions as :class:`parkact_common.deadline.Rest` says (``realtime_rest_s``: only
        that long once a period under SCHED_FIFO) and otherwise returns to be polled again.
        Each step is timed (:class:`parkact_common.deadline.LastStep`): a late tick is counted
        under what held it up."""
        step, clock = self.step, self.step.clock
        until = deadlines.until_next()
        if until <= 0.0:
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


def run_node(factory, label: str, args=None, executor_factory=None, setup_errors=()) -> int:
    """``main`` of a parkact node: a bad parameter is one clear line and exit code 2; SIGINT and
    SIGTERM end it cleanly (exit code 0).

    The signals only set a flag that the spin loop checks between ``spin_once`` calls: rclpy's
    own handling raises KeyboardInterrupt asynchronously, wherever the interpreter is, and once
    in the middle of a message take that surfaced as a RuntimeError and exit code 1.
    ``executor_factory`` builds the executor after ``rclpy.init`` (default single-threaded).
    A node may list hot-path subscriptions in ``drained_subscriptions`` (see :func:`drain`) and
    have a ``close()`` that runs on the way out (the recorder finalises its file there).
    ``setup_errors``: further exception types a node raises for bad setup (one line, exit 2).
    """
    import signal
    import sys
    import threading

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from .params_io import ParameterError
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        node = factory()
    except (ParameterError, FileNotFoundError, *setup_errors) as exc:
        print(f"{label}: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = executor_factory() if executor_factory else SingleThreadedExecutor()
    executor.add_node(node)
    hot_path = HotPath(node)
    try:
        while not stop.is_set() and rclpy.ok():
            if not hot_path.spin(executor):
                executor.spin_once(timeout_sec=0.1)
        drain(getattr(node, "drained_subscriptions", ()))     # what is still queued
    finally:
        if hasattr(node, "close"):
            node.close()
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
