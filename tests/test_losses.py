"""The recorder's loss counts: gaps in a topic's stamps (no ROS), and a real-time recording
whose recorder is stopped for a while, its losses in the file's metadata and in `parkact report`."""
import contextlib
import json
import os
import signal
import subprocess
import sys
import time
import warnings

import rclpy

from parkact_bag.losses import LossCounter, from_metadata, to_metadata
from parkact_bag.silence import SilenceWatch


def test_gaps_in_the_stamps_are_counted_in_periods_of_the_topic():
    c = LossCounter(learn=10)
    t = [k * 1e-3 for k in range(100)]
    del t[60:63]                                   # three samples missing
    del t[80]                                      # and one
    for s in t:
        c.observe(s)
    assert c.period_s == 1e-3 and c.missing == 4 and c.samples == 96
    slow = LossCounter(learn=10)                   # a topic every 10 periods is not missing 9 of 10
    for k in range(50):
        slow.observe(k * 1e-2)
    assert slow.missing == 0 and slow.period_s == 1e-2
    early = LossCounter(learn=10)                  # a gap while still learning the period counts too
    for s in [0.0, 0.001, 0.004] + [0.004 + k * 1e-3 for k in range(1, 20)]:
        early.observe(s)
    assert early.missing == 2
    assert from_metadata(to_metadata({"/a": c}))["/a"]["missing_by_stamp"] == 4


@contextlib.contextmanager
def _recorded_realtime_stack(tmp_path, probe_name):
    """A real-time stack and its recorder (to ``rt.mcap``), brought up, with a probe node; yields
    (stack, probe, bag, exit codes: filled once it stopped)."""
    from parkact_bringup.stack import Stack
    from ros_util import start_stack
    bag = tmp_path / "rt.mcap"
    rclpy.init()
    node = rclpy.create_node(probe_name)
    st = Stack(timing="realtime", record=bag, log_dir=tmp_path)
    codes = {}
    try:
        start_stack(st, node)
        yield st, node, bag, codes
    finally:
        node.destroy_node()
        codes.update(st.stop())
        rclpy.try_shutdown()


def test_a_silent_reader_is_due_a_new_one_each_second_a_few_times_and_never_for_its_nodes_own_stall():
    now = [0.0]
    w = SilenceWatch(silence_s=1.0, tries=3, clock=lambda: now[0])

    def at(t):
        now[0] = t
        return [topic for topic, _ in w.silent()]
    w.heard("/a")
    w.watch("/b")                                   # a new reader, never heard
    assert at(0.5) == []
    w.heard("/a")
    assert at(1.2) == ["/b"]                        # /a heard at 0.5: not yet
    assert w.tried("/b") == 1
    assert at(1.6) == ["/a"] and w.tried("/a") == 1
    assert at(2.3) == ["/b"] and w.tried("/b") == 2
    assert at(2.7) == ["/a"]
    w.spared("/a")                                  # samples were waiting: no try spent
    assert w.tried("/a") == 1
    assert at(3.4) == ["/b"] and w.tried("/b") == 3  # the last try: then left alone until heard
    for t in (3.9, 4.5, 5.4, 6.3, 7.2, 8.1):
        now[0] = t
        w.heard("/a")
        assert at(t) == []
    w.heard("/b")                                   # heard again: watched afresh, its tries back to 0
    assert w.tries["/b"] == 0 and at(8.4) == [] and at(9.3) == ["/a", "/b"]
    # the node itself did not run for 3 s: its own silence, not its readers'; watched again from then
    w.heard("/a")
    w.heard("/b")
    assert at(12.3) == [] and at(13.0) == [] and at(13.4) == ["/a", "/b"]
    w.forget("/a")
    assert at(13.5) == ["/b"]


def test_a_real_time_recording_counts_what_a_stalled_recorder_lost(tmp_path):
    from ros_util import require_real_time, spin_until
    # beside another real-time stack (its plant polling a core under SCHED_FIFO) this one's plant
    # takes the other core, and the recorder, at normal priority, got too little CPU to catch up
    # within 30 s: what is tested here needs a machine that holds a 1 kHz loop
    require_real_time()
    with _recorded_realtime_stack(tmp_path, "losses_probe") as (st, node, bag, _):
        time.sleep(2.0)
        rec = st.procs["recorder"]
        os.killpg(rec.pid, signal.SIGSTOP)          # stopped for 2.5 s in real time: the writers cannot wait
        time.sleep(2.5)
        os.killpg(rec.pid, signal.SIGCONT)
        resumed = time.time()
        # DDS takes 1.5-5 s (more on a busy machine) to move past what it lost: the gap shows in
        # the file only once samples after it are written, so wait for the recorder's progress
        # (the oldest newest stamp it holds, wall clock in real time) to pass the resumption
        from parkact_ros.qos import PROGRESS_QOS
        from rosgraph_msgs.msg import Clock
        progress = []
        node.create_subscription(Clock, "/parkact/recorder/progress",
                                 lambda m: progress.append(m.clock.sec + m.clock.nanosec * 1e-9), PROGRESS_QOS)
        resumed_ok = spin_until(node, lambda: progress and progress[-1] > resumed + 0.5, timeout_s=30)
        time.sleep(0.5)
    recorder_log = st.logs().get("recorder", "")
    out = subprocess.run([sys.executable, "-m", "parkact_cli.main", "report", str(bag), "--json"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    losses = json.loads(out.stdout.strip().splitlines()[-1])["losses"]
    pos = losses["/parkact/position"]
    if not resumed_ok:
        # the recorder did not get back to the present within 30 s. Over Fast DDS's shared memory
        # that was 1 run in 6; over UDP 0 of 10 alone, but fresh-clone suites saw DDS serve nothing
        # for 30 s (resubscribing included), or serve again with the recorder, at normal priority
        # beside the real-time loop's core, too starved to catch up (7.9k of 35k samples of current
        # taken, 27k counted missing, motor_command silent for its last 13.7 s). Whichever it was,
        # the stall must be in the file: a gap counted in the stamps, or a silence at the end
        # (the progress is the oldest of the flow topics' newest stamps: the late one may be any)
        from parkact_bag.recorder_node import SILENT_AT_END_S
        warnings.warn("the stalled recorder was not back to the present within 30 s (issue 16): "
                      f"/parkact/position {pos['missing_by_stamp']} missing, "
                      f"{pos['silent_at_end_s']:.1f} s silent at the end")
        assert pos["missing_by_stamp"] >= 400 or pos["silent_at_end_s"] >= SILENT_AT_END_S, \
            (losses, recorder_log[-1500:])
        if pos["missing_by_stamp"]:
            assert "samples missing, as the recorder counted them" in out.stdout, out.stdout
        if any(f["silent_at_end_s"] > 0.0 for f in losses.values()):
            assert "silent for the last" in out.stdout, out.stdout
        return
    assert pos["silent_at_end_s"] == 0.0, losses
    assert pos["period_s"] is not None and abs(pos["period_s"] - 1e-3) < 1e-4
    # the writers keep 100-1000 samples for a reader that does not acknowledge: of 2.5 s at
    # 1 kHz most is gone: a gap in the stamps, and DDS's own count of lost samples
    assert pos["missing_by_stamp"] >= 400, losses
    # DDS's own count comes with its reader's sample-lost events; a reader the recorder replaced
    # after the stall (it logs "subscribed again") never got them: then the stamps alone tell
    resubscribed = "subscribed again" in recorder_log
    assert sum(c["middleware_lost"] for c in losses.values()) > 0 or resubscribed, (losses, recorder_log[-1500:])
    assert "samples missing, as the recorder counted them" in out.stdout
    assert "/parkact/position" in out.stdout


def test_a_real_time_stream_that_ends_in_silence_with_its_writer_there_is_reported(tmp_path):
    """What a recorder that DDS never serves again would record: a wall-stamped flow topic whose
    samples stop while its writer stays on the graph. The file says how long it was silent; a
    stream that resumes after a pause ends with no silence."""
    from parkact_bag.reader import read_bag
    from parkact_bag.losses import METADATA_NAME
    from parkact_bringup.stack import executable
    from parkact_ros.qos import CONTROL_PUB_QOS
    from ros_util import spin_until
    from sensor_msgs.msg import JointState

    def record(path, pause_s, resume, behind_s=0.0):
        rec = subprocess.Popen([str(executable("parkact_bag", "recorder")), "--ros-args", "-p", f"output:={path}",
                                "-p", "topics:=[/parkact/position]"],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
        node = rclpy.create_node("silent_writer")
        pub = node.create_publisher(JointState, "/parkact/position", CONTROL_PUB_QOS)

        def burst(n):
            for _ in range(n):
                msg = JointState()
                stamp_ns = time.time_ns() - int(behind_s * 1e9)
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
                msg.name, msg.position = ["drive_runner"], [0.0]
                pub.publish(msg)
                time.sleep(0.005)
        try:
            assert spin_until(node, lambda: pub.get_subscription_count() > 0, timeout_s=15)
            burst(200)
            time.sleep(pause_s)                       # the writer stays; nothing is sent
            if resume:
                burst(100)
                time.sleep(0.5)
            os.killpg(rec.pid, signal.SIGINT)
            log = rec.communicate(timeout=20)[0].decode()
        finally:
            node.destroy_node()
        return from_metadata(read_bag(path).metadata[METADATA_NAME])["/parkact/position"], log

    rclpy.init()
    try:
        # its samples reach the recorder 2 s after their stamps, as a recorder 2 s behind its
        # socket takes them: still a wall-clock stream (within 1 s of it was once the rule)
        silent, log = record(tmp_path / "silent.mcap", 7.0, resume=False, behind_s=2.0)
        resumed, _ = record(tmp_path / "resumed.mcap", 7.0, resume=True)
    finally:
        rclpy.try_shutdown()
    assert 6.0 <= silent["silent_at_end_s"] <= 12.0, (silent, log)
    assert "silent_at_end_s" in log
    assert resumed["silent_at_end_s"] == 0.0, resumed
    # the pause itself is in the stamps: ~1400 periods of 5 ms
    assert resumed["missing_by_stamp"] >= 1000, resumed


def test_a_stack_stopping_while_its_recorder_is_behind_hands_it_the_last_samples(tmp_path):
    """A real-time stack stopped while its recorder is far behind (stopped here: starved of CPU
    beside busy processes is the same to DDS): the plant's and the controller's writers wait at
    their stop for the recorder to acknowledge (``node.stop_flush_s``), so the file reaches the
    stack's last samples, and what the writers no longer held is a gap counted before them, not a
    tail lost uncounted. (With ``stop_flush_s`` 0 the file here ended at the recorder's stop.)"""
    from parkact_bag.losses import METADATA_NAME
    from parkact_bag.reader import iter_topic, read_bag
    from parkact_ros.qos import stamp_to_s
    from ros_util import exits_report, require_real_time
    require_real_time()
    with _recorded_realtime_stack(tmp_path, "flush_probe") as (st, _, bag, codes):
        time.sleep(1.5)
        rec = st.procs["recorder"]
        os.killpg(rec.pid, signal.SIGSTOP)       # its socket fills; the writers keep their last 100
        time.sleep(1.5)
        stopped_at = time.time()
        for name, p in st.procs.items():
            if name != "recorder":
                os.killpg(p.pid, signal.SIGINT)
        time.sleep(0.3)                           # the writers are waiting for it now
        os.killpg(rec.pid, signal.SIGCONT)
    assert all(c == 0 for c in codes.values()), exits_report(codes, st)
    b = read_bag(bag, ["/parkact/position"])
    last_s = max(stamp_to_s(d.header.stamp) for _, d in iter_topic(b, "/parkact/position", ("header",)))
    assert last_s >= stopped_at - 0.02, (stopped_at - last_s, st.logs()["plant"][-1500:])
    pos = from_metadata(b.metadata[METADATA_NAME])["/parkact/position"]
    # the stop lasted 1.5 s at 1 kHz: more than the socket held is a gap before the last samples
    assert pos["missing_by_stamp"] + pos["middleware_lost"] > 0, pos
