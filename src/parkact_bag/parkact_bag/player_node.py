"""Replay an MCAP recording: the serialized messages again, with their original timing.

Each message is published as recorded (no deserialization) when ``(log_time - t0) / rate``
has passed, on a publisher with the QoS the topic was recorded with (reliability,
durability). A reliable topic is replayed KEEP_ALL: a reader that falls behind holds the
player back (the publish blocks) instead of losing what the writer's history overwrote. With
KEEP_LAST 1000, a recorder stopped for 3 s while 20 000 messages went out received 5 960 and
DDS reported every one acknowledged. ``clock`` publishes ``/clock`` from the recording's publish times, so nodes with
``use_sim_time`` run on the recorded time (the recorded ``/clock`` itself is then skipped).
"""
from __future__ import annotations

import time

import rclpy
import yaml
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from .reader import Bag
from .schema import import_type


def _qos_from_yaml(text: str) -> QoSProfile:
    try:
        items = yaml.safe_load(text) or []
    except yaml.YAMLError:
        items = []
    reliable, transient_local = True, False
    if items and isinstance(items, list) and isinstance(items[0], dict):
        first = items[0]
        reliable = str(first.get("reliability", "reliable")).lower() not in ("best_effort", "2")
        transient_local = str(first.get("durability", "volatile")).lower() in ("transient_local", "1")
    q = (QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE) if reliable else
         QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT))
    if transient_local:
        q.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return q


class Replayer(Node):
    def __init__(self, bag: Bag, rate: float = 1.0, topics=None, clock: bool = False):
        super().__init__("replay")
        if not rate > 0:
            raise ValueError("rate must be > 0")
        self.bag = bag
        self.rate = rate
        self.clock = clock
        self.messages = [m for m in bag.messages if (topics is None or m.topic in topics)
                         and not (clock and m.topic == "/clock")]
        self.messages.sort(key=lambda m: m.log_time_ns)
        self.pubs = {}
        for topic in {m.topic for m in self.messages}:
            cls = import_type(bag.topics[topic])
            self.pubs[topic] = self.create_publisher(cls, topic, _qos_from_yaml(bag.qos.get(topic, "")))
        self.clock_pub = self.create_publisher(Clock, "/clock", 10) if clock else None

    def wait_for_subscribers(self, topics, timeout_s: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if all(self.pubs[t].get_subscription_count() > 0 for t in topics if t in self.pubs):
                return True
            rclpy.spin_once(self, timeout_sec=0.05)
        return False

    def play_once(self) -> int:
        if not self.messages:
            return 0
        t0 = self.messages[0].log_time_ns
        wall0 = time.monotonic_ns()
        clk = Clock()
        for m in self.messages:
            due = wall0 + (m.log_time_ns - t0) / self.rate
            delay = (due - time.monotonic_ns()) * 1e-9
            if delay > 0:
                time.sleep(delay)
            if self.clock_pub is not None:
                clk.clock.sec, clk.clock.nanosec = divmod(m.publish_time_ns, 1_000_000_000)
                self.clock_pub.publish(clk)
            self.pubs[m.topic].publish(m.data)       # serialized bytes, as recorded
        return len(self.messages)

    def flush(self, timeout_s: float = 5.0) -> bool:
        """Wait until every reliable subscriber has acknowledged all that was published.

        Destroying the publishers at once would drop what a busy reader has not yet taken in:
        a reliable writer re-sends only while it exists.
        """
        deadline = time.monotonic() + timeout_s
        return all(p.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))
                   for p in [*self.pubs.values(), *([self.clock_pub] if self.clock_pub else [])])


def play(bag: Bag, rate: float, topics=None, clock: bool = False, loop: bool = False, wait_s: float = 2.0,
         ack_wait_s: float = 5.0, progress=None) -> bool:
    """Republish ``bag`` (once, or until interrupted with ``loop``) in a ROS session of its own;
    ``progress(n_messages, n_loops)`` after each pass. Returns whether every reliable subscriber
    acknowledged the last messages within ``ack_wait_s``."""
    from parkact_ros.node_main import ros_session
    with ros_session():
        node = Replayer(bag, rate, topics, clock)
        try:
            node.wait_for_subscribers(list(node.pubs), timeout_s=wait_s)
            loops = 0
            while True:
                n = node.play_once()
                loops += 1
                if progress:
                    progress(n, loops)
                if not loop:
                    break
            return node.flush(timeout_s=ack_wait_s)
        except KeyboardInterrupt:
            return True
        finally:
            node.destroy_node()
