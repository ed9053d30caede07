"""The one place that uses rclpy's private C extension (``parkact_ros.hot_path``): each call it
makes exists with the signature it uses, so an rclpy that changes them fails here, loudly."""
import inspect
import time

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from std_msgs.msg import String

from parkact_ros import hot_path


def test_the_private_rclpy_calls_of_the_hot_path_exist():
    for dotted in hot_path.PRIVATE_API:
        owner, _, attr = dotted.partition(".")
        obj = getattr(_rclpy, owner)
        assert not attr or hasattr(obj, attr), f"rclpy's C extension lost {dotted}"


def test_a_message_is_waited_for_and_taken_through_them():
    rclpy.init()
    try:
        node = rclpy.create_node("hot_path_probe")
        got = []
        sub = node.create_subscription(String, "/hot_path_probe", got.append, 10)
        pub = node.create_publisher(String, "/hot_path_probe", 10)
        hp = hot_path.HotPath(node, housekeeping_s=0.001)
        hp.subscriptions = [sub]
        pub.publish(String(data="x"))
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        for _ in range(200):
            hp.spin(executor)
            if got:
                break
        assert [m.data for m in got] == ["x"]
        assert "take_message" in dir(sub.handle)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_a_stream_as_fast_as_its_handling_does_not_hold_a_round():
    """Each message handled makes the next one arrive (a stream as fast as its handling, as to
    a starved controller). A round takes at most what each queue holds (its depth, 1 here)
    and moves on, so the executor's timers run between rounds; taken until none was left, the
    round never ended (here: until the feed stopped, after 30)."""
    import time

    from rclpy.qos import QoSProfile, ReliabilityPolicy
    rclpy.init()
    try:
        node = rclpy.create_node("hot_path_feed")
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        pub = node.create_publisher(String, "/hot_path_feed", qos)
        fed, ticks = [], []

        def feed(msg):
            fed.append(msg.data)
            if len(fed) < 30:
                pub.publish(String(data=str(len(fed))))
                time.sleep(0.02)                    # delivered meanwhile: the queue is never empty
        sub = node.create_subscription(String, "/hot_path_feed", feed, qos)
        node.create_timer(0.001, lambda: ticks.append(len(fed)))
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        hp = hot_path.HotPath(node, housekeeping_s=0.0)
        hp.subscriptions = [sub]
        deadline = time.monotonic() + 10.0
        while not sub.get_publisher_count() and time.monotonic() < deadline:
            time.sleep(0.01)
        pub.publish(String(data="0"))
        hp._wait([sub], 5.0)
        assert hot_path.drain([sub]) == 1 and fed == ["0"], fed
        while len(fed) < 10 and time.monotonic() < deadline:
            hp.spin(executor)
        assert len(fed) >= 10 and ticks and min(ticks) < 10, (fed, ticks)     # the timer ran meanwhile
        left = 30 - len(fed)
        assert hot_path.drain([sub], bounded=False) == left                      # the rest, at once
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_no_other_module_imports_rclpy_impl():
    import pathlib
    root = pathlib.Path(inspect.getfile(hot_path)).resolve().parents[3]
    if not (root / "src").is_dir():                 # an installed copy: the source tree is elsewhere
        root = pathlib.Path(__file__).resolve().parents[1]
    users = [p for p in (root / "src").rglob("*.py") if "rclpy.impl" in p.read_text()]
    assert [p.name for p in users] == ["hot_path.py"], users


class _StepClock:
    """A clock that moves ``step_s`` on every reading: the loop's own calls are what pass time."""

    def __init__(self, step_s):
        self.t_s, self.step_s = 0.0, step_s

    def __call__(self):
        self.t_s += self.step_s
        return self.t_s


class _EmptySubscription:
    """A hot subscription that has nothing queued; records how long before the loop's next
    deadline it was looked at."""
    msg_type, raw, callback = String, False, None

    def __init__(self, deadlines):
        self.deadlines, self.taken_before_s, self.handle = deadlines, [], self

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def take_message(self, msg_type, raw):
        self.taken_before_s.append(self.deadlines.next_s - self.deadlines.clock.t_s)
        return None


class _NoExecutor:
    def spin_once(self, timeout_sec):
        pass


def _takes_in_final_stretch(final_approach_s, stretch_s=2.5e-5, period_s=1e-3):
    from parkact_common.deadline import Deadlines, Rest
    deadlines = Deadlines(period_s, clock=_StepClock(1e-6))
    sub = _EmptySubscription(deadlines)
    hp = hot_path.HotPath(node=None, final_approach_s=final_approach_s)
    hp.rest = Rest(None, spin_s=1.0)                  # never block: poll the whole period
    hp.subscriptions = [sub]
    late = []
    hp.periodic = (deadlines, late.append)
    while deadlines.ticks < 5:
        hp.spin(_NoExecutor())
    return sum(0.0 < before_s <= stretch_s for before_s in sub.taken_before_s), max(late)


def test_a_periodic_loop_polls_the_clock_alone_on_the_final_approach_to_a_deadline():
    """An empty take costs ~14 us on a loaded machine, the clock 0.5 us: within
    ``final_approach_s`` of a deadline the real-time plant's loop takes no message, so that a
    take cannot start its tick late (a loop that takes up to the deadline does: the control)."""
    takes, late_s = _takes_in_final_stretch(final_approach_s=3e-5)
    assert takes == 0 and late_s < 3e-6
    takes_without, _ = _takes_in_final_stretch(final_approach_s=0.0)
    assert takes_without > 0


def test_the_lost_sample_count_is_read_without_the_executor():
    """``message_lost_total`` reads a subscription's MESSAGE_LOST status through the rmw event
    handle that rclpy keeps private: 0 for a new reader, None for one created without the
    callback (a recorder reads it at its stop, when the callback's last report may still wait)."""
    from rclpy.event_handler import SubscriptionEventCallbacks
    rclpy.init()
    try:
        node = rclpy.create_node("hot_path_lost")
        counted = node.create_subscription(String, "/hot_path_lost", lambda m: None, 10,
                                           event_callbacks=SubscriptionEventCallbacks(message_lost=lambda i: None))
        plain = node.create_subscription(String, "/hot_path_lost", lambda m: None, 10)
        assert hot_path.message_lost_total(counted) == 0
        assert hot_path.message_lost_total(counted) == 0       # read again: the total, not the change
        assert hot_path.message_lost_total(plain) is None
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_queued_messages_are_taken_oldest_first_with_when_they_arrived():
    rclpy.init()
    try:
        node = rclpy.create_node("hot_path_queue_probe")
        sub = node.create_subscription(String, "/hot_path_queue_probe", lambda m, i: None, 10)
        pub = node.create_publisher(String, "/hot_path_queue_probe", 10)
        deadline = time.monotonic() + 10
        while not sub.get_publisher_count() and time.monotonic() < deadline:
            time.sleep(0.01)
        sent_s = time.monotonic()
        for k in range(3):
            pub.publish(String(data=str(k)))
        time.sleep(0.3)                                   # the node busy elsewhere: nothing taken
        got = []
        assert hot_path.take_queued(sub, lambda m, i: got.append((m.data, hot_path.arrival_s(i)))) == 3
        taken_s = time.monotonic()
        assert [d for d, _ in got] == ["0", "1", "2"]
        # each arrived when it was sent, not when it was taken 0.3 s later
        assert all(sent_s - 0.05 < a < taken_s - 0.2 for _, a in got), (sent_s, taken_s, got)
        assert hot_path.take_queued(sub, lambda m, i: got.append(m)) == 0
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_an_arrival_without_a_stamp_or_stamped_ahead_of_the_clock_is_now():
    assert hot_path.arrival_s({"received_timestamp": 0}, now_s=5.0) == 5.0
    assert hot_path.arrival_s(None, now_s=5.0) == 5.0
    assert hot_path.arrival_s({"received_timestamp": 2_000_000_000}, now_s=5.0, now_wall_ns=1_500_000_000) == 5.0
    assert abs(hot_path.arrival_s({"received_timestamp": 1_000_000_000}, now_s=5.0,
                                  now_wall_ns=1_250_000_000) - 4.75) < 1e-9
