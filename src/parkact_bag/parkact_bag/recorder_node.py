"""ROS 2 recorder node writing rosbag2-compatible MCAP: ``ros2 run parkact_bag recorder``.

Subscribes *serialized* (no deserialize/serialize round trip) to every topic (or the ones
given), found by polling the graph; asks for reliability and durability the publishers
offer (as rosbag2 does) with a deep queue, so a moment's lag loses nothing. The receive
time is the log time, the header stamp the publish time. SIGINT/SIGTERM finalise the file;
after SIGKILL the chunks already written stay readable (see :mod:`parkact_bag.reader`).

Parameters: ``output`` (file), ``topics`` (list; empty: all), ``compression`` (zstd|none),
``chunk_size`` (bytes). Service ``/parkact/recorder/status`` (std_srvs/Trigger) answers the
recorded topics with the messages written so far (``topic=n,...``), so a runner can wait until
the recording is complete.

Lockstep flow control: the recorder publishes ``/parkact/recorder/progress``
(``rosgraph_msgs/Clock``): the sample time up to which every lockstep topic it records has
arrived. A lockstep plant that sees a recorder does not run more than ``node.recorder_lead_s``
ahead of it, so a recorder that falls behind (descheduled on a busy machine) holds the
simulation instead of losing samples from the writers' queues: lossless by construction.
"""
from __future__ import annotations

import signal
import struct
import sys
import time

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from parkact_ros.hot_path import HotPath, drain, message_lost_total
from parkact_ros.qos import PROGRESS_QOS, matching_qos
from parkact_ros.wire import header_stamp_s
from parkact_ros.node_main import run_node

from .losses import METADATA_NAME, LossCounter, to_metadata
from .schema import BagError, import_type, qos_yaml
from .silence import STALL_RESUBSCRIBE_S, SilenceWatch
from .writer import BagWriter

SKIP = {"/parameter_events", "/rosout"}
#: each topic's reader keeps this many samples not yet taken (20 s at 1 kHz): with 1000 a burst
#: overflowed it while the recorder was busy writing, and the samples were gone
READER_DEPTH = 20000
# (a flow topic silent STALL_RESUBSCRIBE_S after samples came, its writers still there: the reader
# is subscribed again, each second, at most RESUBSCRIBE_TRIES times a silence. After a real-time
# recorder was stopped (SIGSTOP) for 2.5 s, Fast DDS resumed delivery in 1.5-5 s mostly, and
# once not within 30 s: the recording went on empty)
#: a real-time flow topic silent this long (wall) at the end with its writer on the graph is
#: reported (``silent_at_end_s``); a plant's own stop (deactivate, then leave the graph) is shorter
SILENT_AT_END_S = 5.0
#: a flow topic whose first sample is stamped this close (s) to the wall clock is a real-time one
#: (a lockstep plant's simulation time starts at 0). Within 1 s took a real-time topic for a
#: lockstep one when the recorder was 1.2 s behind at the start: its silence then went unreported
WALL_STAMPED_WITHIN_S = 600.0
#: what a lockstep plant writes every period: the recorder's progress is the oldest of their newest stamps
FLOW_TOPICS = ("/parkact/position", "/parkact/current", "/parkact/supply", "/parkact/motor_command", "/clock",
               "/parkact/plant/state", "/parkact/joint_states")


class Recorder(Node):
    def __init__(self):
        super().__init__("recorder")
        self.declare_parameter("output", "")
        self.declare_parameter("topics", [""])
        self.declare_parameter("compression", "zstd")
        self.declare_parameter("chunk_size", 256 * 1024)
        self.add_on_set_parameters_callback(self._refuse_changes)
        out = self.get_parameter("output").value
        if not out:
            raise BagError("parameter 'output' (the MCAP file) is required")
        self.wanted = {t for t in self.get_parameter("topics").value if t}
        self.bag = BagWriter(out, self.get_parameter("compression").value, int(self.get_parameter("chunk_size").value))
        self.subs = {}
        self._sub_args: dict = {}                      # topic -> (type, callback, QoS): to subscribe again
        self.silence = SilenceWatch()                 # the flow topics once heard: their readers' silences
        self._last_sample: dict[str, float] = {}      # flow topic -> when its last sample came (monotonic)
        self._wall_stamped: dict[str, bool] = {}      # flow topic -> stamped on the wall clock (real time)
        self._silent_seen: dict[str, float] = {}      # flow topic -> last seen silent with a writer (monotonic)
        self._lost_before: dict[str, int] = {}
        # the executor (the discovery and progress timers, the status service) only every 10 ms:
        # each run rebuilds a wait set of every entity (~0.3-0.6 ms); every 2 ms it cost a burst
        # a fifth of the recorder's time (bench record: 26-29k msgs/s then, 63-67k now)
        self.hot_path = HotPath(self, housekeeping_s=0.01)
        self.create_timer(0.1, self.discover, clock=rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME))
        self.create_service(Trigger, "/parkact/recorder/status", self.on_status)
        self.pub_progress = self.create_publisher(Clock, "/parkact/recorder/progress", PROGRESS_QOS)
        self.latest: dict[str, float] = {}
        self.failed = ""                              # why recording stopped (a full disk), or ""
        self.losses: dict[str, LossCounter] = {}      # the flow topics' gaps and the middleware's lost samples
        self._progress_s = self._published_s = float("-inf")
        # (each advance of 10 ms goes out at once; the rest, caught up, within 5 ms)
        self.create_timer(0.005, self.publish_progress,
                          clock=rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME))
        self.discover()
        self.get_logger().info(f"recording to {out}" + (f" ({', '.join(sorted(self.wanted))})" if self.wanted else ""))

    def _refuse_changes(self, params) -> SetParametersResult:
        # the file, its topics and its chunks are fixed when the recording starts
        names = ", ".join(p.name for p in params)
        return SetParametersResult(successful=False, reason=f"{names}: read when the recording starts; "
                                   "start another recorder to change it")

    def discover(self):
        self._watch_silence()
        self._resubscribe_stalled()
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs or topic in SKIP or (self.wanted and topic not in self.wanted):
                continue
            if topic.startswith("/parkact/recorder") or len(types) != 1:
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue
            offered = [p.qos_profile for p in pubs]
            qos = matching_qos(offered, depth=READER_DEPTH)
            type_name = types[0]
            try:
                msg_cls = import_type(type_name)
                self.bag.add_topic(topic, type_name, qos_yaml(offered))
            except (BagError, ImportError, AttributeError) as exc:
                self.get_logger().warn(f"not recording {topic}: {exc}")
                self.subs[topic] = None
                continue
            write = (lambda data, t=topic: self.write_flow(t, data)) if topic in FLOW_TOPICS else \
                (lambda data, t=topic: self._write(t, data))
            if topic in FLOW_TOPICS:
                self.losses[topic] = LossCounter()
            self._sub_args[topic] = (msg_cls, write, qos)
            self._subscribe(topic)

    def _subscribe(self, topic: str, best_effort: bool = False) -> None:
        msg_cls, write, qos = self._sub_args[topic]
        if best_effort:
            qos = QoSProfile(history=qos.history, depth=qos.depth, durability=qos.durability,
                             reliability=ReliabilityPolicy.BEST_EFFORT)
        events = None
        if topic in FLOW_TOPICS:
            base = self._lost_before.get(topic, 0)
            events = SubscriptionEventCallbacks(
                message_lost=lambda info, t=topic, b=base: self._middleware_lost(t, int(info.total_count), b))
        self.subs[topic] = self.create_subscription(msg_cls, topic, write, qos, raw=True, event_callbacks=events)
        # taken directly by the spin loop: the executor's per-message dispatch would cap the
        # recorder at a few thousand messages a second
        self.hot_path.subscriptions.append(self.subs[topic])

    def _resubscribe_stalled(self) -> None:
        if self.failed:
            return
        for topic, silent_s in self.silence.silent():
            self.silence.tried(topic)
            if not self.get_publishers_info_by_topic(topic) or self.subs.get(topic) is None:
                continue
            old = self.subs[topic]
            if drain([old]):
                # samples were waiting: the recorder was behind (starved of a core), not DDS
                # silent; a new reader would have thrown them away
                self.silence.spared(topic)
                continue
            self.hot_path.subscriptions.remove(old)
            self.destroy_subscription(old)
            self._lost_before[topic] = self.losses[topic].middleware_lost
            # a real-time stream again best effort: its writers cannot re-send what the stall cost
            # anyway, and a reliable reader joining a writer thousands of samples in has no
            # re-send state to get stuck in (after a 2.5 s stall, 2 of 4 fresh-clone suites saw
            # 30 s of nothing through five new reliable readers; eProsima/Fast-DDS#6456)
            real_time = bool(self._wall_stamped.get(topic))
            self._subscribe(topic, best_effort=real_time)
            self.get_logger().warn(f"{topic}: no sample for {silent_s:.1f} s with its writers alive: subscribed "
                                   f"again{' best effort' if real_time else ''} (the gap is counted from the stamps)")

    def _middleware_lost(self, topic: str, total: int, before: int = 0) -> None:
        # (a reader subscribed again starts its own count: the earlier reader's is kept)
        self.losses[topic].middleware_lost = before + total

    def _count_middleware_lost_now(self) -> None:
        """Each flow reader's lost samples read from the middleware itself, before the counts are
        written: the callback's last report may still wait for the executor
        (:func:`parkact_ros.hot_path.message_lost_total`)."""
        for topic, sub in self.subs.items():
            if sub is None or topic not in self.losses:
                continue
            total = message_lost_total(sub)
            if total is not None:
                self._middleware_lost(topic, total, self._lost_before.get(topic, 0))

    def _write(self, topic: str, data: bytes) -> bool:
        if self.failed:
            return False
        try:
            self.bag.write(topic, data, time.time_ns())
            return True
        except OSError as exc:
            # a full disk (ENOSPC, EDQUOT, EFBIG): stop, say so; the chunks written stay readable
            self.failed = f"{exc.strerror or exc} writing {self.bag.path}"
            n = sum(self.bag.counts.values())
            self.get_logger().error(f"recording stopped: {self.failed}; {n} messages recorded, readable up to the "
                                    "last complete chunk (parkact report/replay recover them)")
            for sub in list(self.hot_path.subscriptions):
                self.hot_path.subscriptions.remove(sub)
                self.destroy_subscription(sub)
            signal.raise_signal(signal.SIGTERM)        # the node ends as on a stop signal
            return False

    def write_flow(self, topic: str, data: bytes) -> None:
        if not self._write(topic, data):
            return
        try:
            self.latest[topic] = header_stamp_s(data)
        except (struct.error, IndexError):
            return
        self.losses[topic].observe(self.latest[topic])
        self._last_sample[topic] = time.monotonic()
        self.silence.heard(topic)
        if topic not in self._wall_stamped:
            self._wall_stamped[topic] = abs(self.latest[topic] - time.time()) < WALL_STAMPED_WITHIN_S
        self._progress_s = min(self.latest.values())
        if self._progress_s - self._published_s >= 0.01:
            self.publish_progress()

    def publish_progress(self) -> None:
        if self._progress_s > self._published_s:
            self._published_s = self._progress_s
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(int(round(self._progress_s * 1e9)), 1_000_000_000)
            self.pub_progress.publish(msg)

    def _watch_silence(self) -> None:
        """When each real-time flow topic was last seen silent with its writer still on the graph.
        (A lockstep writer waits for the recorder: its stamps are simulation time, and it is left out.)"""
        now = time.monotonic()
        for topic, last in self._last_sample.items():
            if self._wall_stamped.get(topic) and now - last > STALL_RESUBSCRIBE_S and self.count_publishers(topic):
                self._silent_seen[topic] = now

    def _note_silence_at_end(self) -> None:
        """A real-time flow topic that ended in silence while its writer was there: DDS lost the
        tail, or the writer paused; the recorder cannot tell which, so the silence is reported as
        it is (:mod:`parkact_bag.losses`)."""
        self._watch_silence()
        for topic, counter in self.losses.items():
            last, seen = self._last_sample.get(topic), self._silent_seen.get(topic)
            if last is None or seen is None or seen - last < SILENT_AT_END_S:
                continue
            counter.silent_at_end_s = seen - last
            self.get_logger().warn(f"{topic}: nothing received for {seen - last:.1f} s at the end with its writer "
                                   "still there (lost in DDS, or the writer paused): reported as silent_at_end_s")

    def on_status(self, req, resp):
        recorded = sorted(t for t, s in self.subs.items() if s is not None)
        resp.success = True
        resp.message = ",".join(f"{t}={self.bag.counts.get(t, 0)}" for t in recorded)
        return resp

    def close(self):
        if self.failed:
            try:
                self.bag.close()
            except OSError:
                pass                                  # no room for the summary: a reader recovers the chunks
            print(f"recorder: stopped early ({self.failed}): {sum(self.bag.counts.values())} messages written to "
                  f"{self.bag.path}", flush=True)
            return
        if self.losses:
            self._count_middleware_lost_now()
            self._note_silence_at_end()
            self.bag.add_metadata(METADATA_NAME, to_metadata(self.losses))
            lost = {t: c.missing + c.middleware_lost for t, c in self.losses.items() if c.missing or c.middleware_lost}
            print(f"recorder: samples missing on the flow topics: {lost or 'none'}", flush=True)
        self.bag.close()
        total = sum(self.bag.counts.values())
        print(f"recorder: {total} messages on {len(self.bag.counts)} topics written to {self.bag.path}", flush=True)


def main(args=None) -> int:
    return run_node(Recorder, "recorder", args, setup_errors=(BagError,))


if __name__ == "__main__":
    sys.exit(main())
