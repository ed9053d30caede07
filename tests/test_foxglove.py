"""The running stack live in Foxglove, seen by a client written here from the protocol's
specification (https://github.com/foxglove/ws-protocol, subprotocol ``foxglove.sdk.v1``) with
the ``websockets`` library alone: server info, the advertised channels and their ``ros2msg``
schemas, messages decoded from the advertised schema alone (mcap_ros2's dynamic CDR reader,
which knows nothing of parkact), and a gear request published by the client reaching the
actuator."""
import asyncio
import json
import os
import signal
import socket
import struct
import time

import pytest
import rclpy
import websockets
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from parkact_bringup.stack import Stack
from ros_util import exits_report, start_stack

SUBPROTOCOL = "foxglove.sdk.v1"
OP_MESSAGE_DATA = 0x01          # server -> client: subscription id u32, log time u64, payload
OP_CLIENT_MESSAGE_DATA = 0x01   # client -> server: channel id u32, payload
# a session done stops reading, so the server's close frame may wait behind the 1 kHz data
# still queued: websockets' 10 s default close timeout was spent on half the sessions
CLOSE_TIMEOUT_S = 2.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def served():
    rclpy.init()
    port = free_port()
    st = Stack(timing="lockstep", foxglove_port=port)
    node = rclpy.create_node("foxglove_probe")
    try:
        start_stack(st, node)
        yield st, port
    finally:
        node.destroy_node()
        codes = st.stop()
        rclpy.try_shutdown()
    assert all(c == 0 for c in codes.values()), exits_report(codes, st)


def _run(st, session):
    """``asyncio.run(session)``; a session that fails or times out says what the bridge logged."""
    try:
        return asyncio.run(session)
    except (AssertionError, TimeoutError) as exc:
        raise AssertionError(f"{exc!r}\nthe bridge's log, its end:\n{st.logs()['foxglove'][-4000:]}") from exc


async def _subscribe(ws, want_topics, deadline):
    """Wait for the server info and the channels of ``want_topics``; subscribe to them.
    Returns (server info, channels by id, topic by subscription id, decoder by subscription id)."""
    assert ws.subprotocol == SUBPROTOCOL
    info, channels = None, {}
    while info is None or not set(want_topics) <= {c["topic"] for c in channels.values()}:
        assert time.monotonic() < deadline, (info, [c["topic"] for c in channels.values()])
        raw = await asyncio.wait_for(ws.recv(), timeout=deadline - time.monotonic())
        if isinstance(raw, str):
            msg = json.loads(raw)
            if msg["op"] == "serverInfo":
                info = msg
            elif msg["op"] == "advertise":
                channels.update({c["id"]: c for c in msg["channels"]})
    by_topic = {c["topic"]: c for c in channels.values()}
    subs, decoders = {}, {}
    for k, topic in enumerate(want_topics, start=1):
        c = by_topic[topic]
        assert c["encoding"] == "cdr" and c["schemaEncoding"] == "ros2msg", c
        decoders[k] = generate_dynamic(c["schemaName"], c["schema"])[c["schemaName"]]
        subs[k] = topic
    await ws.send(json.dumps({"op": "subscribe",
                              "subscriptions": [{"id": k, "channelId": by_topic[t]["id"]} for k, t in subs.items()]}))
    return info, channels, subs, decoders


async def _session(port, want_topics, publish_gear=None, until=None, timeout_s=30.0):
    """Connect, wait for the channels, subscribe; decode messages until ``until(decoded)``."""
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], close_timeout=CLOSE_TIMEOUT_S) as ws:
        deadline = time.monotonic() + timeout_s
        info, channels, subs, decoders = await _subscribe(ws, want_topics, deadline)
        decoded = {}
        if publish_gear is not None:
            await ws.send(json.dumps({"op": "advertise", "channels": [
                {"id": 7, "topic": "/parkact/gear_request", "encoding": "cdr", "schemaName": "parkact_msgs/msg/GearRequest"}]}))
        sent = 0.0
        while until is None or not until(decoded):
            assert time.monotonic() < deadline, {t: len(v) for t, v in decoded.items()}
            raw = await asyncio.wait_for(ws.recv(), timeout=deadline - time.monotonic())
            if isinstance(raw, bytes) and raw[0] == OP_MESSAGE_DATA:
                sub_id, log_time = struct.unpack_from("<IQ", raw, 1)
                decoded.setdefault(subs[sub_id], []).append(decoders[sub_id](raw[13:]))
            # (sent again each second until it takes, as a user clicks a Publish panel's button again:
            # the first may reach a selector that is not yet READY)
            if publish_gear is not None and decoded.get("/parkact/status") and time.monotonic() - sent > 1.0:
                payload = serialize_dynamic("parkact_msgs/msg/GearRequest", GEAR_REQUEST_SCHEMA)[
                    "parkact_msgs/msg/GearRequest"]({"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
                                                    "gear": publish_gear, "source": "foxglove-test"})
                await ws.send(struct.pack("<BI", OP_CLIENT_MESSAGE_DATA, 7) + payload)
                sent = time.monotonic()
            if until is None:
                break
        return info, channels, decoded


# the GearRequest schema as the client knows it from the interface (the ros2msg text of the contract)
GEAR_REQUEST_SCHEMA = """uint8 GEAR_P=0
uint8 GEAR_NOT_P=1
uint8 GEAR_R=2
uint8 GEAR_N=3
uint8 GEAR_D=4
uint8 GEAR_UNKNOWN=255
std_msgs/Header header
uint8 gear
string source
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def test_server_info_channels_and_messages_decoded_from_their_schema(served):
    st, port = served
    topics = ["/parkact/status", "/parkact/position", "/parkact/plant/state"]
    info, channels, decoded = _run(st, _session(
        port, topics, until=lambda d: all(len(d.get(t, [])) >= 3 for t in topics)))
    assert "clientPublish" in info["capabilities"] and "cdr" in info.get("supportedEncodings", [])
    served_topics = {c["topic"] for c in channels.values()}
    assert {"/parkact/motor_command", "/parkact/current", "/parkact/status", "/diagnostics"} <= served_topics
    assert all(c["schema"].strip() for c in channels.values())
    # the action's topics too: their types have no .msg, so their schema is ros2idl, as rosbag2 stores it
    by_topic = {c["topic"]: c for c in channels.values()}
    feedback = by_topic["/parkact/shift/_action/feedback"]
    assert feedback["schemaEncoding"] == "ros2idl" and "module parkact_msgs" in feedback["schema"], feedback
    status = decoded["/parkact/status"][-1]
    assert status.state in range(0, 10) and hasattr(status, "faults")
    pos = decoded["/parkact/position"][-1]
    assert list(pos.name) == ["drive_runner"] and -2e-3 < pos.position[0] < 30e-3
    truth = decoded["/parkact/plant/state"][-1]
    assert -1e-3 < truth.cable_position < 13e-3


def test_a_client_publishes_a_gear_request_and_the_actuator_shifts(served):
    st, port = served
    from parkact_common.codes import Gear, State

    def in_not_p(d):
        return any(s.state == State.READY and s.gear == Gear.NOT_P for s in d.get("/parkact/status", []))
    _run(st, _session(port, ["/parkact/status"], publish_gear=int(Gear.NOT_P), until=in_not_p, timeout_s=60))
    assert "client" in st.logs()["foxglove"] and "publishes on /parkact/gear_request" in st.logs()["foxglove"]


def test_a_client_may_not_publish_elsewhere(served):
    st, port = served

    async def go():
        async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], close_timeout=CLOSE_TIMEOUT_S) as ws:
            await ws.send(json.dumps({"op": "advertise", "channels": [
                {"id": 3, "topic": "/parkact/motor_command", "encoding": "cdr",
                 "schemaName": "parkact_msgs/msg/MotorCommand"}]}))
            await ws.send(struct.pack("<BI", OP_CLIENT_MESSAGE_DATA, 3) + b"\x00\x01\x00\x00" + b"\x00" * 24)
            await asyncio.sleep(0.5)
    asyncio.run(go())
    deadline = time.monotonic() + 5
    while "advertised /parkact/motor_command (cdr): refused" not in st.logs()["foxglove"]:
        assert time.monotonic() < deadline, st.logs()["foxglove"]
        time.sleep(0.1)


def test_a_watched_stream_silent_with_its_writer_alive_gets_a_new_reader_and_flows_again(served):
    # the plant frozen 2.5 s: /parkact/position silent while its writer is still on the graph, as
    # when the bridge's reader never matched or never heard it (a fresh-clone suite at 2069c9a:
    # 0 of its samples in 30 s beside 29 608 of /parkact/plant/state). In lockstep the stack
    # waits for the plant; nothing faults.
    st, port = served
    plant = st.procs["plant"]
    stop_s = 2.5

    async def go():
        async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], close_timeout=CLOSE_TIMEOUT_S) as ws:
            deadline = time.monotonic() + 60
            _, _, subs, decoders = await _subscribe(ws, ["/parkact/position"], deadline)
            before, after = 0, 0
            resumed_ns = None
            while after < 3:
                assert time.monotonic() < deadline, (before, after)
                raw = await asyncio.wait_for(ws.recv(), timeout=deadline - time.monotonic())
                if not (isinstance(raw, bytes) and raw[0] == OP_MESSAGE_DATA):
                    continue
                _, log_time = struct.unpack_from("<IQ", raw, 1)
                assert list(decoders[1](raw[13:]).name) == ["drive_runner"]
                if resumed_ns is None:
                    before += 1
                    if before == 3:
                        os.kill(plant.pid, signal.SIGSTOP)
                        try:
                            await asyncio.sleep(stop_s)
                        finally:
                            os.kill(plant.pid, signal.SIGCONT)
                        resumed_ns = time.time_ns()
                elif log_time > resumed_ns:
                    after += 1
            return before, after

    before, after = _run(st, go())
    log = st.logs()["foxglove"]
    assert "/parkact/position: no sample for" in log and "subscribed again (try 1 of" in log, log[-2000:]
    assert before == 3 and after == 3
