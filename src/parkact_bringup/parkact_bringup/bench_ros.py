"""``parkact bench stack`` and ``parkact bench record``: figures of the ROS processes over DDS."""
from __future__ import annotations

import json
import time

from parkact_common.parent import child_env

from parkact_sim.bench_plant import PERIOD_S, missing_periods
from parkact_sim.loop_figures import LOOP_CAUSES, combine, loop_json, loop_text


def loop_floor(duration_s: float) -> dict:
    """The same real-time loop with no ROS (:mod:`parkact_sim.loop_floor`), in a process of
    its own as the plant is: what the machine itself misses."""
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-m", "parkact_sim.loop_floor", "--duration", f"{duration_s:g}"],
                         capture_output=True, text=True, timeout=duration_s + 120.0, env=child_env())
    if out.returncode:
        raise RuntimeError(f"loop_floor failed ({out.returncode}): {out.stderr.strip()[-300:]}")
    return json.loads(out.stdout)


def lockstep_floor(periods: int, messages: str = "one") -> dict:
    """The lockstep loop with nothing in it (:mod:`parkact_bringup.lockstep_floor`): two
    processes, one message each way per period (``messages="stack"``: the stack's messages)."""
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-m", "parkact_bringup.lockstep_floor", "--periods", str(periods),
                          "--messages", messages], capture_output=True, text=True, timeout=180.0, env=child_env())
    if out.returncode:
        raise RuntimeError(f"lockstep_floor failed ({out.returncode}): {out.stderr.strip()[-300:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def realtime_stack(duration_s: float) -> dict:
    """The three nodes in real time for ``duration_s`` after the plant's warm-up: the plant's own
    record of how late each tick ran after its deadline (its samples are stamped with the
    deadline, so stamps would hide it)."""
    import tempfile
    from pathlib import Path

    import rclpy

    from parkact_plant.params import load_plant_node_params

    from .stack import Stack
    warmup_s = load_plant_node_params().realtime_stats_after_s
    node = rclpy.create_node("parkact_bench_launcher")
    with tempfile.TemporaryDirectory() as logs:
        figures = Path(logs) / "plant-loop.json"
        with Stack(timing="realtime", log_dir=Path(logs),
                   overrides={"plant": {"node": {"loop_figures_file": str(figures)}}}) as stack:
            stack.bring_up(node, lambda t: rclpy.spin_once(node, timeout_sec=t))
            t0 = time.monotonic()
            while time.monotonic() - t0 < duration_s + warmup_s:       # the plant's figures skip it
                time.sleep(0.2)
                stack.check_alive()
            stack.stop()
        node.destroy_node()
        if not figures.is_file():
            raise RuntimeError(f"the real-time plant wrote no loop figures: {(Path(logs) / 'plant.log').read_text()[-300:]}")
        return json.loads(figures.read_text())


def bench_stack(as_json: bool, realtime_s: float = 60.0, rounds: int = 3, foxglove: bool = False) -> int:
    """Three processes over DDS: lockstep real-time factor on the demo scenario (first to last
    sample, start-up excluded), and the real-time plant's period error over ``realtime_s``
    (the plant's own record of each tick's start after its deadline: p50, p99; a tick a period
    or more late, or a period given up, is a missed one).

    Side by side with the real-time stack, the same loop runs with no ROS
    (:func:`loop_floor`): the misses the machine itself sets as a floor. This machine's noise
    drifts over minutes (the floor alone misses 9-37 periods in 20 s runs a minute apart), so the
    two alternate in ``rounds`` runs of ``realtime_s / rounds`` each; the lockstep figures are
    each the best of ``rounds`` runs.
    """
    import rclpy

    from parkact_sim.scenario import load_scenario
    from parkact_bringup.scenario_node import ScenarioRunner
    from .stack import Stack

    import tempfile
    from pathlib import Path

    from parkact_common.params_io import deep_merge
    sc = load_scenario("demo")
    rclpy.init()

    def lockstep(plant_over, rtf=0.0, with_foxglove=False):
        import socket
        port = None
        if with_foxglove:
            with socket.socket() as sk:
                sk.bind(("127.0.0.1", 0))
                port = sk.getsockname()[1]
        with tempfile.TemporaryDirectory() as logs, \
                Stack(timing="lockstep", overrides={"plant": deep_merge(sc.plant, plant_over),
                                                    "controller": sc.controller}, log_dir=Path(logs),
                      real_time_factor=rtf, foxglove_port=port) as st:
            runner = ScenarioRunner(sc.events, sc.duration_s)
            runner.wait_ready(st)
            # (wall, sim) at each progress call (every 0.25 s of sim time), first to last: the
            # start-up before the first sample and the draining after the last are left out
            marks = []
            runner.run(progress=lambda r: marks.append((time.monotonic(), r.t_s)) if r.t_s > 0.0 else None)
            wall = marks[-1][0] - marks[0][0]
            sim = marks[-1][1] - marks[0][1]
            runner.destroy_node()
            st.stop()
            log = (Path(logs) / "plant.log").read_text().splitlines()
            budget = [ln.split("per step: ")[-1] for ln in log if "per step:" in ln]
            if rtf > 0.0:
                # paced: the speed as the plant's pacer achieved it, from its first paced sample.
                # Seen from here, each mark arrives a little late (the runner shares a core):
                # one late first mark made a run paced at 1.0 look 1.016x
                achieved = [float(ln.split("achieved ")[-1].split("x")[0]) for ln in log if ": achieved " in ln]
                if not achieved:
                    raise RuntimeError(f"the paced plant logged no achieved factor: {log[-3:]}")
                wall = sim / achieved[-1]
        return sim, wall, (budget or ["?"])[-1]
    try:
        # the unpaced demo and the loop's two floors in turn, ``rounds`` times: the machine's
        # speed drifts over seconds (each is the best of its rounds)
        runs, floor_runs, message_floor_runs, fox_runs = [], [], [], []
        for _ in range(rounds):
            runs.append(lockstep({}))
            if foxglove:
                fox_runs.append(lockstep({}, with_foxglove=True))     # the same, the Foxglove bridge beside it
            periods = int(round(runs[-1][0] / PERIOD_S))
            floor_runs.append(lockstep_floor(periods))
            message_floor_runs.append(lockstep_floor(periods, "stack"))
        sim, wall, budget = max(runs, key=lambda r: r[0] / r[1])
        floor_rtf = max(f["rtf"] for f in floor_runs)
        message_floor_rtf = max(f["rtf"] for f in message_floor_runs)
        # the same with the ground truth at 100 Hz: what the 1 kHz truth costs
        sim10, wall10, budget10 = lockstep({"node": {"truth_every_n": 10}})
        lockstep_rtf = sim / wall
        # paced at 1.0, as the stack runs by default: how close to the asked speed
        sim_p, wall_p, _ = lockstep({}, rtf=1.0)
        floors, stacks = [], []
        for _ in range(rounds):
            floors.append(loop_floor(realtime_s / rounds))
            stacks.append(realtime_stack(realtime_s / rounds))
    finally:
        rclpy.try_shutdown()
    rt, floor = combine(stacks), combine(floors)
    paced_rtf = sim_p / wall_p
    figures = ({"lockstep_rtf": lockstep_rtf, "lockstep_floor_rtf": floor_rtf,
                "lockstep_vs_floor": lockstep_rtf / floor_rtf,
                "lockstep_rtf_by_round": [r[0] / r[1] for r in runs],
                "lockstep_floor_rtf_by_round": [f["rtf"] for f in floor_runs],
                "lockstep_message_floor_rtf": message_floor_rtf,
                "lockstep_vs_message_floor": lockstep_rtf / message_floor_rtf,
                "lockstep_rtf_truth_every_10": sim10 / wall10,
                "paced_rtf_asked": 1.0, "paced_rtf": paced_rtf, "paced_rtf_error": abs(paced_rtf - 1.0)}
               | loop_json("realtime", rt) | loop_json("floor", floor)
               | {"realtime_missed_periods_by_round": [r["missed"] for r in stacks],
                  "floor_missed_periods_by_round": [r["missed"] for r in floors],
                  # the bounds, judged in the same run
                  "realtime_missed_bound": 1.2 * floor["missed"] + 10,
                  "realtime_missed_within_bound": rt["missed"] <= 1.2 * floor["missed"] + 10,
                  "realtime_p99_bound_s": 1.5 * floor["p99_s"],
                  "realtime_p99_within_bound": rt["p99_s"] <= 1.5 * floor["p99_s"]})
    if foxglove:
        fox = max(r[0] / r[1] for r in fox_runs)
        figures |= {"lockstep_rtf_foxglove": fox, "lockstep_rtf_foxglove_by_round": [r[0] / r[1] for r in fox_runs],
                    "foxglove_rtf_ratio": fox / lockstep_rtf,
                    # what the bridge costs the loop, best against best (faster with it is noise: no cost)
                    "foxglove_cost": max(0.0, 1.0 - fox / lockstep_rtf),
                    "foxglove_within_5_percent": fox / lockstep_rtf >= 0.95}
    if as_json:
        print(json.dumps(figures))
        return 0
    if foxglove:
        print(f"with the Foxglove bridge beside it (no client): {figures['lockstep_rtf_foxglove']:.2f}x, "
              f"{figures['foxglove_rtf_ratio']:.3f} of the stack without (best of {len(fox_runs)} each, alternating; "
              f"costs at most 5 %: "
              f"{'yes' if figures['foxglove_within_5_percent'] else 'NO'})")
    print(f"lockstep, demo scenario, 3 processes, 1 kHz: {sim:.2f} s simulated in {wall:.2f} s wall = "
          f"{lockstep_rtf:.2f}x real time (plant per step: {budget})")
    print(f"  its floor, two processes exchanging one message each way per period, no physics or control: "
          f"{floor_rtf:.2f}x; the stack at {lockstep_rtf / floor_rtf:.2f} of it (best of {len(runs)} each)")
    print(f"  the same loop with the stack's messages (3 samples + ground truth out, 1 command back), no physics or "
          f"control: {message_floor_rtf:.2f}x; the stack at {lockstep_rtf / message_floor_rtf:.2f} of it")
    print(f"  the same, ground truth at 100 Hz (node.truth_every_n 10): {sim10 / wall10:.2f}x (plant per step: {budget10})")
    print(f"  paced at 1.0 (the default): {paced_rtf:.4f}x as the plant's pacer achieved it over {sim_p:.2f} s "
          f"simulated (error {abs(paced_rtf - 1.0) * 100:.2f} %)")
    print(f"real time, {rounds} rounds of {realtime_s / rounds:g} s, the stack and the same loop without ROS in turn "
          f"(p50, p99: the worst round's)")
    for label, f, runs in (("the stack", rt, stacks), ("without ROS (the machine's floor)", floor, floors)):
        print("  " + loop_text(label, f, f"; by round {', '.join(str(r['missed']) for r in runs)}"))
    print(f"  bounds: missed {rt['missed']} <= 1.2 x floor + 10 = {figures['realtime_missed_bound']:.0f}: "
          f"{'yes' if figures['realtime_missed_within_bound'] else 'NO'}; p99 {rt['p99_s'] * 1e6:.0f} us <= "
          f"1.5 x floor = {figures['realtime_p99_bound_s'] * 1e6:.0f} us: {'yes' if figures['realtime_p99_within_bound'] else 'NO'}")
    print("  " + LOOP_CAUSES)
    return 0


def _cpu_by_thread(pid: int) -> dict[int, float]:
    """CPU seconds (user + system) of each thread of process ``pid``."""
    import psutil
    try:
        return {t.id: t.user_time + t.system_time for t in psutil.Process(pid).threads()}
    except psutil.Error:
        return {}


def _recorded_demo(path, load: int = 0, fifo_priority: int = 1) -> tuple[int, float, list]:
    """The demo recorded in lockstep, unpaced, with ``load`` busy processes beside it (the first
    under SCHED_FIFO where permitted): periods missing on its 1 kHz topics, its real-time
    factor, the busy processes' scheduling."""
    import subprocess
    import sys

    from parkact_bag.reader import read_bag
    from parkact_common.load import busy
    with busy(load, fifo_priority) as notes:
        proc = subprocess.run([sys.executable, "-m", "parkact_bringup.run_ros", "--scenario", "demo", "--record",
                               str(path), "--rtf", "0"], capture_output=True, text=True, timeout=600,
                              env=child_env())
    if proc.returncode != 0:
        raise RuntimeError(proc.stdout + proc.stderr)
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    bag = read_bag(path)
    drops = 0
    for topic in ("/parkact/position", "/parkact/current", "/parkact/motor_command", "/parkact/plant/state",
                  "/parkact/joint_states", "/clock"):
        drops += missing_periods([m.publish_time_ns * 1e-9 for m in bag.of(topic)], PERIOD_S)
    return drops, res["sim_s"] / res["wall_s"], notes


def _recorded_realtime(path, duration_s: float) -> dict:
    """The real-time stack recorded for ``duration_s``: the recorder's loss counts per flow topic,
    the plant's loop figures, and the stamp of the last position sample in the file."""
    import tempfile
    from pathlib import Path

    import rclpy

    from parkact_bag.losses import METADATA_NAME, from_metadata
    from parkact_bag.reader import iter_topic, read_bag
    from parkact_ros.qos import stamp_to_s
    from .stack import Stack
    with tempfile.TemporaryDirectory() as logs:
        rclpy.init()
        try:
            node = rclpy.create_node("bench_record_rt")
            figures = Path(logs) / "loop.json"
            with Stack(timing="realtime", record=path, log_dir=Path(logs),
                       overrides={"plant": {"node": {"loop_figures_file": str(figures)}}}) as st:
                st.bring_up(node, lambda t: rclpy.spin_once(node, timeout_sec=t))
                time.sleep(duration_s)
            node.destroy_node()
            plant = json.loads(figures.read_text()) if figures.is_file() else {}
        finally:
            rclpy.try_shutdown()
    bag = read_bag(path)
    last_s = max((stamp_to_s(d.header.stamp) for _, d in iter_topic(bag, "/parkact/position", ("header",))),
                 default=float("nan"))
    return from_metadata(bag.metadata.get(METADATA_NAME, {})), plant, last_s


#: the best-effort bursts' offered rates, msgs/s: the highest the recorder takes whole is its throughput
#: free of the reliable transfer's cost (which bounds the reliable burst on a machine of few cores)
BEST_EFFORT_RATES = (40000, 60000, 80000, 100000)


def bench_record(as_json: bool, n_messages: int = 20000, load: int = 0, realtime_s: float = 60.0) -> int:
    """Recorder throughput against the raw mcap writer, and drops while recording the demo
    (and, with ``load``, the same beside that many busy processes: ``demo_drops_loaded``).

    Best effort: the same burst offered at each of :data:`BEST_EFFORT_RATES` on its own topic
    (no acknowledgements, nothing re-sent): what the recorder took of each, and the highest
    rate it took whole (``recorder_best_effort_msgs_per_s``).

    Raw: ``n_messages`` serialized PlantState through :class:`BagWriter` alone. Recorder: the
    same count published as fast as rclpy can from this process to the recorder node (another
    process), from its first to its last log time. Drops: gaps in the 1 kHz topics of a
    recorded lockstep demo (every period must be there).
    """
    import os
    import signal
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    import rclpy
    from parkact_msgs.msg import PlantState
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message

    from parkact_bag.reader import read_bag
    from parkact_bag.writer import BagWriter
    from .stack import executable

    tmp = Path(tempfile.mkdtemp(prefix="parkact-bench-"))
    data = serialize_message(PlantState())
    w = BagWriter(tmp / "raw.mcap")
    w.add_topic("/bench", "parkact_msgs/msg/PlantState", "")
    t0 = time.perf_counter()
    for k in range(n_messages):
        w.write("/bench", data, k * 1000, k * 1000)
    w.close()
    raw_rate = n_messages / (time.perf_counter() - t0)

    out = tmp / "rec.mcap"
    be_topics = [f"/bench/best_effort_{rate // 1000}k" for rate in BEST_EFFORT_RATES]
    rec = subprocess.Popen([str(executable("parkact_bag", "recorder")), "--ros-args", "-p", f"output:={out}",
                            "-p", f"topics:=[/bench,{','.join(be_topics)}]"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           start_new_session=True, env=child_env())
    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    # the writer keeps the whole burst until acknowledged: what is lost is lost at the recorder
    pub = node.create_publisher(PlantState, "/bench",
                                QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=n_messages,
                                           reliability=ReliabilityPolicy.RELIABLE))
    be_pubs = [node.create_publisher(PlantState, topic, QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=n_messages,
                                                                   reliability=ReliabilityPolicy.BEST_EFFORT))
               for topic in be_topics]
    try:
        deadline = time.monotonic() + 20
        while any(p.get_subscription_count() == 0 for p in (pub, *be_pubs)) and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        # serialized beforehand (parkact_ros.wire) and published as bytes: building a message
        # object per publish held this side to ~28k msgs/s, below what the recorder takes
        from parkact_ros import wire
        burst = [wire.encode_plant_state(k // 1000, (k % 1000) * 1_000_000, *(0.0,) * 8, False, False, False, 0.0,
                                         0, 0.0) for k in range(n_messages)]
        cpu_before = _cpu_by_thread(rec.pid), _cpu_by_thread(os.getpid())
        t_pub = time.perf_counter()
        for k, data in enumerate(burst):
            pub.publish(data)
            if k % 500 == 499:
                time.sleep(0.001)                 # let reliable acknowledgements flow
        pub_rate = n_messages / (time.perf_counter() - t_pub)
        time.sleep(2.0)
        cpu_after = _cpu_by_thread(rec.pid), _cpu_by_thread(os.getpid())
        for rate, be in zip(BEST_EFFORT_RATES, be_pubs):
            t_be = time.perf_counter()
            for k, data in enumerate(burst):
                be.publish(data)
                if k % 100 == 99:                 # paced: the rate offered
                    ahead = t_be + (k + 1) / rate - time.perf_counter()
                    if ahead > 0:
                        time.sleep(ahead)
            time.sleep(1.0)
    finally:
        os.killpg(rec.pid, signal.SIGINT)
        rec.wait(20)
        node.destroy_node()
        rclpy.try_shutdown()
    def taken_per_s(msgs) -> float:
        """Messages over the span of their receive times (0 for fewer than two)."""
        span_s = (msgs[-1].log_time_ns - msgs[0].log_time_ns) * 1e-9 if len(msgs) > 1 else float("inf")
        return len(msgs) / span_s

    recorded = read_bag(out)
    got = recorded.of("/bench")
    rec_rate = taken_per_s(got)
    lost_bench = n_messages - len(got)

    be_rows = {}
    for rate, topic in zip(BEST_EFFORT_RATES, be_topics):
        msgs = recorded.of(topic)
        be_rows[str(rate)] = {"taken": len(msgs), "lost": n_messages - len(msgs), "msgs_per_s": taken_per_s(msgs)}
    whole = [r["msgs_per_s"] for r in be_rows.values() if r["lost"] == 0]
    be_rate = max(whole) if whole else 0.0
    # what the burst cost in CPU: the recorder's own thread (taking and writing; DDS receives on
    # its own threads), and everything both processes spent. On a machine of few cores the
    # transfer itself is the ceiling: cores / CPU per message, whatever the recorder does
    rec_cpu = {tid: cpu_after[0][tid] - cpu_before[0].get(tid, 0.0) for tid in cpu_after[0]}
    pub_cpu = {tid: cpu_after[1][tid] - cpu_before[1].get(tid, 0.0) for tid in cpu_after[1]}
    rec_main_s = rec_cpu.get(rec.pid, 0.0)
    total_cpu_s = sum(rec_cpu.values()) + sum(pub_cpu.values())
    n_got = max(1, len(got))
    capacity = n_got / rec_main_s if rec_main_s > 0 else float("inf")
    ceiling = (os.cpu_count() or 1) * n_got / total_cpu_s if total_cpu_s > 0 else float("inf")

    rt_losses, rt_plant, rt_last_s = (_recorded_realtime(tmp / "realtime.mcap", realtime_s) if realtime_s > 0
                                      else ({}, {}, float("nan")))
    # the end of the recording against the plant's last sample: a tail the recorder never got is
    # in no count (nothing after it shows the gap)
    rt_tail_s = max(0.0, rt_plant["last_sample_s"] - rt_last_s) if "last_sample_s" in rt_plant else float("nan")
    # what the recording lacks of what the plant sent: its missing samples less the periods the
    # plant's loop lost itself (no sample went out for those)
    plant_gaps = rt_plant.get("gap_periods", 0)
    rt_recorder_lost = max((rt_losses.get(t, {}).get("missing_by_stamp", 0) - plant_gaps
                            for t in ("/parkact/position", "/parkact/current", "/parkact/supply")), default=0)
    try:
        drops, demo_rtf, _ = _recorded_demo(tmp / "demo.mcap")
        loaded = _recorded_demo(tmp / "demo-loaded.mcap", load) if load else None
    except RuntimeError as exc:
        print(exc, file=sys.stderr)
        return 1
    figures = {"recorder_msgs_per_s": rec_rate, "raw_writer_msgs_per_s": raw_rate, "demo_drops": drops,
               "recorder_lost_in_burst": lost_bench, "recorder_vs_raw": rec_rate / raw_rate, "demo_rtf": demo_rtf,
               # the yardstick of the recorder's rate: how fast the burst went out (it cannot take faster)
               "publisher_msgs_per_s": pub_rate,
               # the recorder's thread's CPU per message, and the rate that allows it with a core
               # of its own; the machine's ceiling for the transfer (cores / both processes' CPU
               # per message: publishing, DDS on both sides, recording)
               "recorder_cpu_us_per_msg": 1e6 * rec_main_s / n_got, "recorder_capacity_msgs_per_s": capacity,
               "raw_writer_us_per_msg": 1e6 / raw_rate, "recorder_capacity_vs_raw": capacity / raw_rate,
               "transfer_cpu_us_per_msg": 1e6 * total_cpu_s / n_got, "transfer_ceiling_msgs_per_s": ceiling,
               # best effort, offered at each rate: what was taken; the highest taken whole
               "recorder_best_effort_by_rate": be_rows, "recorder_best_effort_msgs_per_s": be_rate,
               "recorder_best_effort_vs_raw": be_rate / raw_rate,
               # the real-time stack recorded, as the recorder counted its losses
               "realtime_recorded_s": realtime_s,
               "realtime_missing_by_stamp": sum(c["missing_by_stamp"] for c in rt_losses.values()),
               "realtime_middleware_lost": sum(c["middleware_lost"] for c in rt_losses.values()),
               "realtime_losses_by_topic": rt_losses,
               "realtime_plant_lost_periods": plant_gaps,
               "realtime_tail_lost_s": rt_tail_s,
               "realtime_recorder_lost": max(0, rt_recorder_lost) + sum(c["middleware_lost"] for c in rt_losses.values())}
    if loaded:
        figures |= {"load_processes": load, "demo_drops_loaded": loaded[0], "demo_rtf_loaded": loaded[1],
                    "load_scheduling": loaded[2]}
    if as_json:
        print(json.dumps(figures))
        return 0
    print(f"raw mcap writer (BagWriter, zstd, {n_messages} PlantState): {raw_rate:10.0f} msgs/s")
    print(f"recorder node (another process, reliable, as fast as rclpy publishes): {rec_rate:10.0f} msgs/s, "
          f"{lost_bench} of {n_messages} lost")
    print(f"real-time stack recorded for {realtime_s:g} s: {figures['realtime_missing_by_stamp']} samples missing "
          f"by the stamps, {figures['realtime_middleware_lost']} lost in DDS; by topic: "
          + ", ".join(f"{t} {c['missing_by_stamp']}" for t, c in rt_losses.items()))
    print(f"  the plant's own loop lost {plant_gaps} periods (no sample went out): the recording lacks "
          f"{figures['realtime_recorder_lost']} of what the plant sent; the file ends {rt_tail_s * 1e3:.0f} ms before "
          "the plant's last sample")
    print(f"  (the burst went out at {pub_rate:.0f} msgs/s: the recorder cannot take faster than that)")
    print(f"recorder / raw writer: {rec_rate / raw_rate:.2f}")
    print("best effort, the burst offered at " + ", ".join(f"{int(r) // 1000}k" for r in be_rows) + " msgs/s: taken "
          + ", ".join(f"{v['taken']} ({v['msgs_per_s']:.0f}/s)" for v in be_rows.values())
          + f"; the highest taken whole {be_rate:.0f} msgs/s, {be_rate / raw_rate:.2f} of the raw writer")
    print(f"  CPU: the recorder's thread {figures['recorder_cpu_us_per_msg']:.1f} us a message (with a core of its "
          f"own: {capacity:.0f} msgs/s, {capacity / raw_rate:.2f} of the raw writer's {1e6 / raw_rate:.1f} us); "
          f"the transfer, both processes: {figures['transfer_cpu_us_per_msg']:.1f} us a message, a ceiling of "
          f"{ceiling:.0f} msgs/s on {os.cpu_count()} cores")
    print(f"recorded lockstep demo at 1 kHz, unpaced: {drops} periods missing on the six 1 kHz topics, "
          f"{demo_rtf:.2f}x real time")
    if loaded:
        print(f"  the same beside {load} busy processes ({'; '.join(loaded[2])}): {loaded[0]} periods missing, "
              f"{loaded[1]:.2f}x real time")
    return 0
