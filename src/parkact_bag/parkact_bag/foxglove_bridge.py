"""``ros2 run parkact_bag foxglove_bridge``: the running stack live in Foxglove.

Serves every parkact topic over the Foxglove WebSocket protocol (``foxglove.sdk.v1``) with the
``foxglove-sdk`` package's server, as ``foxglove_bridge`` does for ROS 2: one channel per
topic, its schema the type's ``ros2msg`` text as rosbag2 stores it, or ``ros2idl`` for the
types without a ``.msg`` (the Shift action's feedback and status;
:func:`parkact_bag.schema.schema_for`), its messages the CDR bytes as they came (taken raw:
nothing is deserialized here). Topics are found by polling the graph, as the recorder finds
them, and advertised; a topic is subscribed to only while a client subscribes to its channel,
so a bridge nobody watches costs the 1 kHz loop no reader. A watched topic whose reader hears
nothing while its writers live gets a new reader (:meth:`FoxgloveBridge._resubscribe_silent`).
Clients may publish on ``/parkact/gear_request`` (CDR, or JSON with the field names): a
Publish panel in Foxglove shifts the actuator; anything else a client advertises is refused
with the reason in the log.

Parameters: ``port`` (8765), ``host`` (127.0.0.1; 0.0.0.0 to serve the network), ``topics``
(empty: every topic but the graph's own).
"""
from __future__ import annotations

import json
import sys
import threading
import time

import rclpy
from parkact_msgs.msg import GearRequest
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from rclpy.serialization import deserialize_message

from parkact_ros.hot_path import HotPath, drain
from parkact_ros.node_main import run_node
from parkact_ros.qos import REQUEST_QOS, matching_qos

from .recorder_node import FLOW_TOPICS
from .schema import BagError, import_type, schema_for
from .silence import SilenceWatch

SKIP = {"/parameter_events", "/rosout"}
#: what a client may publish (the driver's request; the selector validates it like any other)
CLIENT_TOPICS = {"/parkact/gear_request": ("parkact_msgs/msg/GearRequest", GearRequest)}


class FoxgloveBridge(Node):
    def __init__(self):
        super().__init__("foxglove_bridge")
        import foxglove
        self.declare_parameter("port", 8765)
        self.declare_parameter("host", "127.0.0.1")
        self.declare_parameter("topics", [""])
        self.wanted = {t for t in self.get_parameter("topics").value if t}
        self.channels: dict[str, object] = {}
        self.subs = {}                               # topic -> subscription (None: not servable)
        self._known: dict[str, tuple] = {}           # topic -> (message class, QoS) of an advertised channel
        self._watchers: dict[str, set] = {}          # topic -> the client ids subscribed to it
        self._pending: list[str] = []                # topics whose watchers changed (the SDK's thread)
        self._lock = threading.Lock()
        self._client_channels: dict[tuple[int, int], tuple[str, str]] = {}    # (client, channel) -> (topic, encoding)
        self.silence = SilenceWatch()                # the watched topics: their readers' silences
        self.pub_request = self.create_publisher(GearRequest, "/parkact/gear_request", REQUEST_QOS)
        # idle (no client watching) it wakes for its timers alone: it shares the cores with the loop
        self.hot_path = HotPath(self, housekeeping_s=0.01, idle_wait_s=0.2)
        port = int(self.get_parameter("port").value)
        self.server = foxglove.start_server(
            name="parkact", host=self.get_parameter("host").value, port=port,
            capabilities=[foxglove.Capability.ClientPublish], supported_encodings=["cdr", "json"],
            server_listener=_Listener(self))
        steady = rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME)
        self.create_timer(0.5, self.discover, clock=steady)
        # subscriptions are made and dropped in this thread (the executor's), as clients come and go
        self.create_timer(0.1, self.update_subscriptions, clock=steady)
        self.discover()
        self.get_logger().info(f"Foxglove WebSocket server on ws://{self.get_parameter('host').value}:{self.server.port} "
                               "(open it in Foxglove: Open connection -> Foxglove WebSocket; layout "
                               "config/foxglove/parkact.json)")

    def discover(self):
        import foxglove
        for topic, types in self.get_topic_names_and_types():
            if topic in self.channels or topic in SKIP or (self.wanted and topic not in self.wanted):
                continue
            if len(types) != 1 or not topic.startswith(("/parkact", "/clock", "/diagnostics")):
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue
            type_name = types[0]
            try:
                msg_cls = import_type(type_name)
                encoding, text = schema_for(type_name)
                schema = foxglove.Schema(name=type_name, encoding=encoding, data=text.encode())
            except (BagError, ImportError, AttributeError) as exc:
                self.get_logger().warn(f"not serving {topic}: {exc}")
                self.channels[topic] = None
                continue
            self.channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="cdr")
            qos = matching_qos([p.qos_profile for p in pubs], depth=100)
            if topic in FLOW_TOPICS:
                # the 1 kHz streams best effort: a viewer wants the newest, not re-sends; and a
                # reliable volatile reader subscribing late to a writer thousands of samples in
                # once received nothing for 30 s (the suite, a client watching /parkact/position
                # beside /parkact/plant/state, which only has samples once watched; Fast DDS's
                # late-joiner GAP handling, eProsima/Fast-DDS#6456, is one such cause)
                qos.reliability = ReliabilityPolicy.BEST_EFFORT
            self._known[topic] = (msg_cls, qos)
            self.subs.setdefault(topic, None)

    def watch(self, client_id: int, topic: str, on: bool) -> None:
        """A client (un)subscribed to ``topic``'s channel (the SDK's thread)."""
        with self._lock:
            w = self._watchers.setdefault(topic, set())
            (w.add if on else w.discard)(client_id)
            self._pending.append(topic)
        self.get_logger().info(f"client {client_id} {'subscribed to' if on else 'unsubscribed from'} {topic}")

    def update_subscriptions(self) -> None:
        with self._lock:
            pending, self._pending = self._pending, []
            wanted = {t: bool(self._watchers.get(t)) for t in pending}
        for topic, on in wanted.items():
            sub = self.subs.get(topic)
            if on and sub is None and topic in self._known:
                self._subscribe(topic)
                self.silence.watch(topic)
            elif not on and sub is not None:
                self._unsubscribe(topic)
                self.silence.forget(topic)
        self._resubscribe_silent()

    def _subscribe(self, topic: str) -> None:
        msg_cls, qos = self._known[topic]
        self.subs[topic] = sub = self.create_subscription(
            msg_cls, topic, lambda data, t=topic, ch=self.channels[topic]: self._forward(t, ch, data), qos, raw=True)
        self.hot_path.subscriptions.append(sub)

    def _unsubscribe(self, topic: str) -> None:
        sub = self.subs[topic]
        self.hot_path.subscriptions.remove(sub)
        self.destroy_subscription(sub)
        self.subs[topic] = None

    def _forward(self, topic: str, channel, data: bytes) -> None:
        self.silence.heard(topic)
        channel.log(data, log_time=time.time_ns())

    def _resubscribe_silent(self) -> None:
        """A watched topic whose reader has matched fewer writers than the graph holds, or a
        watched 1 kHz stream silent, for a second with its writers alive, gets a new reader
        (:class:`parkact_bag.silence.SilenceWatch`).

        A client watching /parkact/position beside /parkact/plant/state got none of the
        first in 30 s while the second came at 1 kHz (a fresh-clone suite at 2069c9a; the
        reader already best effort): the reader never matched or never heard its writer. The
        recorder does the same for its streams (``Recorder._resubscribe_stalled``).
        """
        for topic, silent_s in self.silence.silent():
            sub = self.subs.get(topic)
            if sub is None:
                continue
            writers, matched = self.count_publishers(topic), sub.get_publisher_count()
            if not writers or not (matched < writers or topic in FLOW_TOPICS):
                self.silence.watch(topic)    # a quiet topic, its reader matched to every writer: again in a second
                continue
            if drain([sub]):
                self.silence.spared(topic)   # samples were waiting: this node was behind, the reader fine
                continue
            self._unsubscribe(topic)
            self._subscribe(topic)
            n = self.silence.tried(topic)
            self.get_logger().warn(
                f"{topic}: no sample for {silent_s:.1f} s, its reader matched to {matched} of {writers} "
                f"writers: subscribed again (try {n} of {self.silence.max_tries})")

    # ---------------------------------------------------------------- client publishing
    def client_advertised(self, client_id: int, channel) -> None:
        topic, encoding = channel.topic, channel.encoding
        if topic not in CLIENT_TOPICS or encoding not in ("cdr", "json"):
            self.get_logger().warn(f"client {client_id} advertised {topic} ({encoding}): refused; clients may "
                                   f"publish {', '.join(CLIENT_TOPICS)} in cdr or json")
            return
        with self._lock:
            self._client_channels[(client_id, channel.id)] = (topic, encoding)
        self.get_logger().info(f"client {client_id} publishes on {topic} ({encoding})")

    def client_unadvertised(self, client_id: int, channel_id: int) -> None:
        with self._lock:
            self._client_channels.pop((client_id, channel_id), None)

    def client_message(self, client_id: int, channel_id: int, data: bytes) -> None:
        with self._lock:
            known = self._client_channels.get((client_id, channel_id))
        if known is None:
            return
        topic, encoding = known
        _, cls = CLIENT_TOPICS[topic]
        try:
            if encoding == "cdr":
                msg = deserialize_message(data, cls)
            else:
                fields = json.loads(data)
                msg = cls(gear=int(fields["gear"]), source=str(fields.get("source", "foxglove")))
        except Exception as exc:  # noqa: BLE001 - whatever a client sends: refused, never published
            self.get_logger().warn(f"client {client_id}: undecodable {topic} message ({exc}): not published")
            return
        if not msg.source:
            msg.source = "foxglove"
        # (the stamp as the client sent it: 0 is "now" on whatever clock the stack runs, as
        # from `ros2 topic pub`; this node's wall clock would be the future in sim time)
        self.pub_request.publish(msg)             # the selector validates it as any other request

    def close(self):
        self.server.stop()


class _Listener:
    """The SDK's callbacks (its own thread), handed to the node."""

    def __init__(self, bridge: FoxgloveBridge):
        self.bridge = bridge

    def on_client_advertise(self, client, channel) -> None:
        self.bridge.client_advertised(client.id, channel)

    def on_client_unadvertise(self, client, client_channel_id) -> None:
        self.bridge.client_unadvertised(client.id, client_channel_id)

    def on_message_data(self, client, client_channel_id, data) -> None:
        self.bridge.client_message(client.id, client_channel_id, data)

    def on_subscribe(self, client, channel) -> None:
        self.bridge.watch(client.id, channel.topic, True)

    def on_unsubscribe(self, client, channel) -> None:
        self.bridge.watch(client.id, channel.topic, False)


def main(args=None) -> int:
    return run_node(FoxgloveBridge, "foxglove_bridge", args, setup_errors=(OSError, RuntimeError))


if __name__ == "__main__":
    sys.exit(main())
