"""Recording, replay and report of rosbag2-compatible MCAP (issue 6)."""
import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from parkact_msgs.msg import ActuatorStatus, Current, PlantState
from rclpy.serialization import serialize_message

from parkact_common.codes import State
from parkact_bag.reader import read_bag
from parkact_bag.writer import BagWriter
from parkact_bringup.stack import executable
from ros_util import exits_report, spin_until

CLI = [sys.executable, "-m", "parkact_cli.main"]
CONTROL_TOPICS = ("/parkact/position", "/parkact/current", "/parkact/motor_command", "/parkact/plant/state",
                  "/parkact/joint_states", "/clock")


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def demo_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "demo.mcap"
    proc = subprocess.run([*CLI, "sim", "--scenario", "demo", "--quiet", "--rtf", "0",
                           "--record", str(path)],
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return path


def test_rosbags_reads_the_recorded_demo(demo_bag):
    from rosbags.highlevel import AnyReader
    with AnyReader([demo_bag]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns["/parkact/plant/state"].msgtype == "parkact_msgs/msg/PlantState"
        assert conns["/parkact/position"].msgtype == "sensor_msgs/msg/JointState"
        last = {}
        counts = {}
        for conn, t_ns, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)         # every message decodes
            assert t_ns >= last.get(conn.topic, 0)          # log times never go back, per topic
            last[conn.topic] = t_ns
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    for topic in CONTROL_TOPICS:                            # 2 s at 1 kHz
        assert counts[topic] >= 2000, (topic, counts[topic])


def test_embedded_schemas_alone_decode_every_message(demo_bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(demo_bag, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        assert summary.statistics.message_count > 12000
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            # (an action's feedback type has no .msg: rosbag2 stores its IDL)
            want = "ros2idl" if ch.topic.endswith("/_action/feedback") else "ros2msg"
            assert summary.schemas[ch.schema_id].encoding == want, ch.topic
            assert "history:" in ch.metadata["offered_qos_profiles"]
        n = 0
        stamps = []
        for schema, channel, message, decoded in reader.iter_decoded_messages(topics=["/parkact/plant/state"]):
            n += 1
            stamp = decoded.header.stamp.sec * 10 ** 9 + decoded.header.stamp.nanosec
            assert message.publish_time == stamp                 # publish time = header stamp
            stamps.append(stamp)
        assert n >= 2000
        gaps = np.diff(stamps)
        assert np.all(gaps == 1_000_000)                         # every period, none dropped


def test_one_decoder_decodes_every_type_of_the_bag_as_rosbags_does(demo_bag):
    """``parkact_bag.reader.decoder`` shared across topics (a script reading several): each
    type with its own layout (one schema id for every type decoded the second type with the
    first's: 73 of 73 statuses undecodable after a transition event)."""
    from rosbags.highlevel import AnyReader
    from parkact_bag.reader import decoder
    bag = read_bag(demo_bag)
    dec = decoder()
    topics = ("/parkact/status", "/parkact/position", "/parkact/current", "/parkact/plant/state",
              "/parkact/motor_command")
    ours = {t: dec(bag, bag.of(t)[-1]) for t in topics}
    with AnyReader([demo_bag]) as reader:
        last = {}
        for conn, _, raw in reader.messages(connections=[c for c in reader.connections if c.topic in topics]):
            last[conn.topic] = reader.deserialize(raw, conn.msgtype)
    for t in topics:
        assert (ours[t].header.stamp.sec, ours[t].header.stamp.nanosec) == \
            (last[t].header.stamp.sec, last[t].header.stamp.nanosec), t
    assert ours["/parkact/status"].message == last["/parkact/status"].message
    assert ours["/parkact/plant/state"].cable_position == last["/parkact/plant/state"].cable_position


def test_schema_text_is_what_rosbag2_writes():
    from parkact_bag.schema import message_definition
    text = message_definition("parkact_msgs/msg/Current")
    installed = (Path(os.environ["PARKACT_ROOT"]) / "src/parkact_msgs/msg/Current.msg").read_text()
    assert text.startswith(installed)
    parts = text.split("\n" + "=" * 80 + "\n")
    assert [p.splitlines()[0] for p in parts[1:]] == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]


def test_replay_recorded_again_gives_the_same_messages(demo_bag, tmp_path):
    """Even with the recorder frozen (SIGSTOP) for 2 s as the replay goes out: a reliable topic is
    replayed with flow control, so a reader behind holds the player back and loses nothing (the
    writer's KEEP_LAST 1000 kept 1 000 of 2 477 here, and DDS reported every one acknowledged)."""
    topics = ["/parkact/plant/state", "/parkact/position"]
    again = tmp_path / "again.mcap"
    rec = subprocess.Popen([str(executable("parkact_bag", "recorder")), "--ros-args", "-p", f"output:={again}",
                            "-p", "topics:=[" + ",".join(topics) + "]"], stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, start_new_session=True)
    rclpy.init()
    node = rclpy.create_node("replay_watch")
    play = None
    try:
        time.sleep(0.5)
        play = subprocess.Popen([*CLI, "replay", str(demo_bag), "--rate", "4", "--topics", *topics, "--wait", "30"],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)

        def recorder_subscribed():
            return all(any(i.node_name == "recorder" for i in node.get_subscriptions_info_by_topic(t)) for t in topics)
        assert spin_until(node, recorder_subscribed, timeout_s=30)
        os.killpg(rec.pid, signal.SIGSTOP)
        time.sleep(2.0)
        os.killpg(rec.pid, signal.SIGCONT)
        out, _ = play.communicate(timeout=120)
        assert play.returncode == 0, out
        time.sleep(1.0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        os.killpg(rec.pid, signal.SIGCONT)
        if play is not None and play.poll() is None:
            os.killpg(play.pid, signal.SIGTERM)
            play.wait(timeout=20)
        os.killpg(rec.pid, signal.SIGINT)
        out, _ = rec.communicate(timeout=20)
    assert rec.returncode == 0, out
    a, b = read_bag(demo_bag, topics), read_bag(again, topics)
    assert not b.recovered
    for t in topics:
        sent, got = [m.data for m in a.of(t)], [m.data for m in b.of(t)]
        first_diff = next((k for k, (x, y) in enumerate(zip(sent, got)) if x != y), min(len(sent), len(got)))
        assert sent == got, f"{t}: {len(sent)} recorded, {len(got)} re-recorded, first difference at {first_diff}"


def test_a_run_waiting_in_vain_for_its_recorder_says_which_topics_it_lacks(tmp_path):
    """The scenario runner starts the clock only once the recorder has subscribed to every topic
    of the run; when that does not come, the error names what was missing and whether anyone
    publishes it (CI once failed a recorded rig run with nothing but "did not subscribe in time")."""
    from parkact_bringup.scenario_node import ScenarioRunner
    rclpy.init()
    runner = ScenarioRunner([], 1.0, rig=True)
    rec = None
    try:
        with pytest.raises(TimeoutError, match="did not answer on /parkact/recorder/status"):
            runner.wait_recorder(time.monotonic() + 1.0)
        # a recorder told to take only the runner's own gear requests: the rest never comes
        rec = subprocess.Popen([str(executable("parkact_bag", "recorder")), "--ros-args", "-p",
                                f"output:={tmp_path / 'some.mcap'}", "-p", "topics:=[/parkact/gear_request]"],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
        with pytest.raises(TimeoutError) as err:
            runner.wait_recorder(time.monotonic() + 8.0)
        said = str(err.value)
        assert "did not subscribe to /parkact/current, " in said and "/parkact/rig/state" in said, said
        assert "/parkact/gear_request" not in said.partition("(")[0], said          # that one it took
        assert said.endswith("(with a publisher: none)"), said
    finally:
        runner.destroy_node()
        rclpy.try_shutdown()
        if rec is not None:
            os.killpg(rec.pid, signal.SIGINT)
            out, _ = rec.communicate(timeout=20)
    assert rec.returncode == 0, out


def test_sigkill_mid_recording_is_recovered_up_to_the_last_chunk(tmp_path):
    path = tmp_path / "killed.mcap"
    rec = subprocess.Popen([str(executable("parkact_bag", "recorder")), "--ros-args", "-p", f"output:={path}",
                            "-p", "topics:=[/test/counter]", "-p", "chunk_size:=4096"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    rclpy.init()
    node = rclpy.create_node("counter")
    pub = node.create_publisher(Current, "/test/counter", 1000)
    try:
        assert spin_until(node, lambda: pub.get_subscription_count() > 0, timeout_s=15)
        # ros2 param set on a running recorder: refused, with the reason
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        from parkact_ros.services import call_service
        cli = node.create_client(SetParameters, "/recorder/set_parameters")
        resp = call_service(cli, SetParameters.Request(parameters=[Parameter("chunk_size", value=1024).to_parameter_msg()]),
                            lambda t: rclpy.spin_once(node, timeout_sec=t), 10.0)
        assert resp is not None and not resp.results[0].successful
        assert "when the recording starts" in resp.results[0].reason
        for k in range(1, 3001):
            msg = Current()
            msg.header.stamp.sec = k
            msg.current = float(k)
            pub.publish(msg)
            if k % 100 == 0:
                rclpy.spin_once(node, timeout_sec=0.0)
                time.sleep(0.01)
        time.sleep(0.5)
        os.killpg(rec.pid, signal.SIGKILL)
        rec.wait(10)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    before = sha(path)
    bag = read_bag(path)
    assert bag.recovered and "not finalised" in bag.note
    from parkact_bag.reader import iter_topic
    values = [d.current for _, d in iter_topic(bag, "/test/counter")]
    assert len(values) > 1000                            # all but the unfinished chunk
    assert values == [float(k) for k in range(1, len(values) + 1)]   # a complete, intact prefix
    assert sha(path) == before                           # reading never modifies the file
    rep = subprocess.run([*CLI, "report", str(path)], capture_output=True, text=True, timeout=60)
    assert "not finalised" in rep.stderr and "Traceback" not in rep.stderr


def _synthetic_bag(path, ramp_s=0.1, stroke_m=12e-3, t_start=1.0, peak_a=5.0, stray_state=None):
    """A run with known figures: the cable moves linearly 0 -> stroke over ramp_s (with
    ``stray_state``, a status naming that state code mid-shift, as damage would leave it)."""
    w = BagWriter(path)
    w.add_topic("/parkact/plant/state", "parkact_msgs/msg/PlantState", "")
    w.add_topic("/parkact/status", "parkact_msgs/msg/ActuatorStatus", "")
    for k in range(0, 2000):
        t = k * 1e-3
        s = PlantState()
        s.header.stamp.sec, s.header.stamp.nanosec = int(t), int(round((t - int(t)) * 1e9))
        frac = min(max((t - t_start) / ramp_s, 0.0), 1.0)
        s.cable_position = s.drive_runner_position = stroke_m * frac
        s.motor_current = peak_a if 0.0 < t - t_start < ramp_s else 0.0
        w.write("/parkact/plant/state", serialize_message(s), int(t * 1e9))
    statuses = [(0.5, State.READY, 0), (t_start, State.SHIFTING, 1), (t_start + 0.3, State.READY, 1)]
    if stray_state is not None:
        statuses.insert(2, (t_start + ramp_s / 2, stray_state, 1))
    for t, state, target in statuses:
        st = ActuatorStatus()
        st.header.stamp.sec, st.header.stamp.nanosec = int(t), int(round((t - int(t)) * 1e9))
        st.state, st.target_gear = int(state), target
        w.write("/parkact/status", serialize_message(st), int(t * 1e9))
    w.close()


def test_report_metrics_on_a_run_with_known_values(tmp_path):
    import json
    path = tmp_path / "known.mcap"
    _synthetic_bag(path)
    proc = subprocess.run([*CLI, "report", str(path), "--json", "--plot", str(tmp_path / "r.png")],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout.strip().splitlines()[-1])["phases"]
    shift = [r for r in rows if r["phase"] == "shift to not-P"][0]
    assert shift["rise_s"] == pytest.approx(0.08, abs=1.5e-3)              # 10 -> 90 % of a 100 ms ramp
    assert shift["settle_s"] == pytest.approx(0.1 * (1 - 0.1e-3 / 12e-3), abs=1.5e-3)
    assert shift["overshoot_frac"] == 0.0
    assert shift["peak_current_a"] == pytest.approx(5.0)
    assert shift["final_position_m"] == pytest.approx(12e-3)
    assert (tmp_path / "r.png").stat().st_size > 10_000
    # comparing a run with itself: no error at all
    cmp = subprocess.run([*CLI, "report", str(path), "--compare", str(path), "--json"], capture_output=True,
                         text=True, timeout=60)
    result = json.loads(cmp.stdout.strip().splitlines()[-1])
    assert all(v == 0.0 for row in result["compare"] for k, v in row.items() if k in ("cable", "current"))


def test_a_status_naming_no_state_is_skipped_and_counted_not_a_crash(tmp_path):
    """(found by the fuzz test: a flipped bit left state 192, and the report raised ValueError)"""
    import json
    path = tmp_path / "stray.mcap"
    _synthetic_bag(path, stray_state=192)
    proc = subprocess.run([*CLI, "report", str(path), "--json"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    assert "1 messages on /parkact/status do not decode" in proc.stderr, proc.stderr
    shift = [r for r in json.loads(proc.stdout.strip().splitlines()[-1])["phases"] if r["phase"] == "shift to not-P"]
    assert len(shift) == 1 and shift[0]["final_position_m"] == pytest.approx(12e-3)


def _bad_files(tmp_path, good):
    data = Path(good).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:40])
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"\x89MCAP0\r\n" + os.urandom(5000))
    not_mcap = tmp_path / "notes.mcap"
    not_mcap.write_text("hello")
    other = tmp_path / "other.mcap"
    from mcap.writer import Writer
    with open(other, "wb") as f:
        w = Writer(f)
        w.start(profile="ros1")
        w.finish()
    return [cut, garbage, not_mcap, other, tmp_path / "missing.mcap"]


def test_bad_bags_give_one_line_errors_and_stay_untouched(tmp_path):
    good = tmp_path / "known.mcap"
    _synthetic_bag(good)
    no_status = tmp_path / "no_status.mcap"
    w = BagWriter(no_status)
    w.add_topic("/parkact/current", "parkact_msgs/msg/Current", "")
    w.write("/parkact/current", serialize_message(Current()), 1)
    w.close()
    cases = [(bad, (["report", str(bad)], ["replay", str(bad), "--wait", "0"])) for bad in _bad_files(tmp_path, good)]
    # a valid bag without the topic asked for
    cases.append((no_status, (["report", str(no_status)],
                              ["replay", str(no_status), "--topics", "/parkact/status", "--wait", "0"])))
    for bad, cmds in cases:
        before = sha(bad) if bad.exists() else None
        for cmd in cmds:
            proc = subprocess.run([*CLI, *cmd], capture_output=True, text=True, timeout=60)
            assert proc.returncode != 0, (bad, cmd, proc.stdout)
            assert "Traceback" not in proc.stderr + proc.stdout, (bad, proc.stderr)
            assert proc.stderr.strip().startswith("parkact:"), (bad, proc.stderr)
        assert (sha(bad) if bad.exists() else None) == before


def test_report_of_the_recorded_demo_times_the_emergency_return_from_the_release(demo_bag):
    """The controller declares EMERGENCY from the measured supply before the cable moves: the
    return is timed from the cable's first move toward P, and the spring brings it there in a few
    ms (the magnet's release delay, then ~250 N on the cable runner)."""
    from parkact_bag.report import report
    from parkact_sim.scenario import load_scenario
    sig, phs, rows = report(read_bag(demo_bag))
    emergency = [r for r in rows if r["phase"] == "emergency return"]
    t_loss = next(e.t_s for e in load_scenario("demo").events if e.kind == "fault")
    assert len(emergency) == 1, rows
    r = emergency[0]
    assert t_loss <= r["release_s"] <= t_loss + 0.02 and r["start_s"] - t_loss <= 0.005
    assert 0.001 < r["return_s"] < 0.05 and abs(r["final_position_m"]) <= 0.1e-3


def test_a_recorder_that_stops_for_a_while_holds_the_lockstep_run_and_loses_nothing(tmp_path):
    """The recorder is frozen (SIGSTOP) for 0.6 s of wall time mid-run, long enough for an
    unpaced lockstep run to fill every writer's queue many times over: the plant waits for it
    (lockstep flow control, /parkact/recorder/progress) and the file has every period."""
    from parkact_sim.bench_plant import missing_periods
    path = tmp_path / "held.mcap"
    proc = subprocess.Popen([*CLI, "sim", "--scenario", "shift_cycle", "--rtf", "0", "--record", str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        recorder = None
        for line in proc.stdout:
            if recorder is None:
                kids = subprocess.run(["pgrep", "-P", str(proc.pid), "-f", "parkact_bag/recorder"],
                                      capture_output=True, text=True).stdout.split()
                recorder = int(kids[0]) if kids else None
            if "t= 0.5" in line or "t= 0.7" in line:
                break
        assert recorder is not None
        os.kill(recorder, signal.SIGSTOP)
        time.sleep(0.6)
        os.kill(recorder, signal.SIGCONT)
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    bag = read_bag(path)
    for topic in CONTROL_TOPICS:
        stamps = [m.publish_time_ns * 1e-9 for m in bag.of(topic)]
        assert len(stamps) > 2500 and missing_periods(stamps, 1e-3) == 0, (topic, len(stamps))


def test_a_shift_through_the_action_is_recorded_goal_feedback_and_result(tmp_path):
    """The Shift action's topics recorded as rosbag2 does: the feedback (no .msg: its schema
    ``ros2idl``) and the goal status; both read back by rosbags from the file alone."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    from parkact_bringup.stack import Stack
    from ros_util import start_stack
    bag = tmp_path / "shift.mcap"
    rclpy.init()
    node = rclpy.create_node("action_record_probe")
    st = Stack(timing="lockstep", record=bag, real_time_factor=0.0)
    try:
        start_stack(st, node)
        status = {}
        node.create_subscription(ActuatorStatus, "/parkact/status", lambda m: status.__setitem__("s", m), 10)
        assert spin_until(node, lambda: "s" in status and status["s"].state == State.READY, 30)
        # the recorder has found the action's topics (it polls the graph every 0.1 s)
        time.sleep(1.0)
        out = subprocess.run([sys.executable, "-m", "parkact_cli.main", "shift", "notP"], capture_output=True,
                             text=True, timeout=60)
        assert out.returncode == 0, out.stdout + out.stderr
    finally:
        node.destroy_node()
        codes = st.stop()
        rclpy.try_shutdown()
    assert all(c == 0 for c in codes.values()), exits_report(codes, st)
    with open(bag, "rb") as f:
        summary = make_reader(f).get_summary()
    chans = {c.topic: c for c in summary.channels.values()}
    fb = chans["/parkact/shift/_action/feedback"]
    schema = summary.schemas[fb.schema_id]
    assert schema.name == "parkact_msgs/action/Shift_FeedbackMessage" and schema.encoding == "ros2idl"
    assert "IDL: parkact_msgs/action/Shift" in schema.data.decode()
    assert summary.statistics.channel_message_counts[fb.id] >= 1
    assert summary.statistics.channel_message_counts[chans["/parkact/shift/_action/status"].id] >= 1
    feedback, statuses = [], []
    with AnyReader([bag]) as reader:
        for conn, t_ns, raw in reader.messages():
            if conn.topic == "/parkact/shift/_action/feedback":
                feedback.append(reader.deserialize(raw, conn.msgtype))
            elif conn.topic == "/parkact/shift/_action/status":
                statuses.append(reader.deserialize(raw, conn.msgtype))
    assert feedback and all(len(m.goal_id.uuid) == 16 for m in feedback)
    assert max(m.feedback.position for m in feedback) > 1e-3            # the runner moved toward not-P
    # the goal ended SUCCEEDED (action_msgs/msg/GoalStatus: 4)
    assert any(s.status == 4 for st_ in statuses for s in st_.status_list)


def test_a_full_disk_stops_the_recorder_which_says_so_and_what_it_wrote_stays_readable(tmp_path):
    """The disk fills (here: the recorder's file size limit, RLIMIT_FSIZE, which fails its writes
    as ENOSPC would): the recorder stops by itself and says why; the file reads back up to its
    last complete chunk."""
    import resource

    from parkact_ros import wire
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    out = tmp_path / "full.mcap"
    limit = 120_000

    def small_disk():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    rec = subprocess.Popen([str(executable("parkact_bag", "recorder")), "--ros-args", "-p", f"output:={out}",
                            "-p", "topics:=[/full_disk]", "-p", "chunk_size:=16384", "-p", "compression:=none"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
                           preexec_fn=small_disk)
    rclpy.init()
    node = rclpy.create_node("full_disk_publisher")
    pub = node.create_publisher(PlantState, "/full_disk", QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                                                                      reliability=ReliabilityPolicy.RELIABLE))
    try:
        assert spin_until(node, lambda: pub.get_subscription_count() > 0, 20)
        k = 0
        deadline = time.monotonic() + 30
        while rec.poll() is None and time.monotonic() < deadline:
            pub.publish(wire.encode_plant_state(k // 1000, (k % 1000) * 1_000_000, *(0.0,) * 8, False, False, False,
                                                0.0, 0, 0.0))
            k += 1
            if k % 50 == 0:
                rclpy.spin_once(node, timeout_sec=0.005)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        if rec.poll() is None:
            os.killpg(rec.pid, signal.SIGKILL)
    log = rec.stdout.read()
    assert rec.wait(10) == 0, log
    assert "recording stopped" in log and "File too large" in log, log
    bag = read_bag(out)
    assert bag.recovered and len(bag.of("/full_disk")) > 100, bag.note
    assert out.stat().st_size <= limit
