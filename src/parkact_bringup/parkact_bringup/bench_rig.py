"""``parkact bench rig``: the rig link at 1 kHz over the MCU emulator, beside its floor.

The stack's rig path (the ``rig`` node and the controller, READY and commanding every period)
against the emulator running the firmware, for ``duration_s`` after a warm-up. Figures from
the rig node's own counters (``/parkact/rig/state``): ``frames_per_s``, ``lost_frames``,
``crc_errors``, ``round_trip_p50_s`` / ``round_trip_p99_s`` (a command sent to the first sample
that reports it applied, at that sample's time: the MCU's, on the host's clock),
``round_trip_receipt_p50_s`` / ``_p99_s`` (the same to the sample's arrival here), ``link_utilisation`` (the busier direction, 8N1 at the configured
baud rate). Side by side, in the same run: the pty itself with no ROS (a frame out, a sample
frame back, between two threads: ``pty_round_trip_p99_s``) and the structural floor of the
round trip, a period (the MCU applies a command at its next tick: ``round_trip_floor_p99_s`` =
the pty's p99 + a period).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from parkact_common.parent import child_env


def pty_round_trip(n: int = 2000) -> dict:
    """A COMMAND frame out and a SAMPLE frame back over a pty, between two threads, no ROS."""
    import tty

    from parkact_plant import rig_protocol as proto
    master, slave = os.openpty()
    tty.setraw(slave)
    cmd = proto.encode(proto.Command(1, 1, 100, 0))
    sample = proto.encode(proto.Sample(1, 0, 0, 0, 0, 0, 0, 0, 1, 0))
    stop = threading.Event()

    def mcu():
        buf = b""
        while not stop.is_set():
            buf += os.read(master, 64)
            while b"\x00" in buf:
                _, buf = buf.split(b"\x00", 1)
                os.write(master, sample)
    t = threading.Thread(target=mcu, daemon=True)
    t.start()
    rtt = []
    for _ in range(n):
        t0 = time.perf_counter()
        os.write(slave, cmd)
        got = b""
        while not got.endswith(b"\x00"):
            got += os.read(slave, 64)
        rtt.append(time.perf_counter() - t0)
    stop.set()
    os.write(slave, cmd)
    t.join(1.0)
    os.close(master)
    os.close(slave)
    a = np.array(rtt)
    return {"p50_s": float(np.percentile(a, 50)), "p99_s": float(np.percentile(a, 99))}


def bench_rig(as_json: bool, duration_s: float = 60.0, warmup_s: float = 3.0) -> int:
    import rclpy
    from parkact_msgs.msg import RigState

    from parkact_common.config import config_path
    from parkact_common.params_io import load_params
    from parkact_plant import rig_protocol as proto
    from parkact_ros.qos import TRUTH_QOS
    from .stack import Stack

    cfg = load_params([config_path("rig.yaml")], "rig")
    period_s = float(load_params([config_path("controller.yaml")], "controller")["control_period_s"])
    baud = int(cfg["baud"])
    floor = pty_round_trip()
    with tempfile.TemporaryDirectory(prefix="parkact-bench-rig-") as tmp:
        link = Path(tmp) / "link"
        emu_figures = Path(tmp) / "emulator.json"
        emu = subprocess.Popen([sys.executable, "-m", "parkact_plant.mcu_emulator", "--pty", str(link),
                                "--figures", str(emu_figures)],
                               stdin=subprocess.PIPE, stdout=open(Path(tmp) / "emulator.log", "w"),
                               stderr=subprocess.STDOUT, start_new_session=True, env=child_env())
        rclpy.init()
        states: list = []
        try:
            deadline = time.monotonic() + 30
            while not link.exists():
                if emu.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError("the MCU emulator did not start: " + (Path(tmp) / "emulator.log").read_text())
                time.sleep(0.05)
            with Stack(timing="realtime", log_dir=Path(tmp), rig_port=str(link)) as st:
                node = rclpy.create_node("parkact_bench_rig")
                recording = {"on": False}
                node.create_subscription(RigState, "/parkact/rig/state",
                                         lambda m: states.append(m) if recording["on"] else None, TRUTH_QOS)
                st.bring_up(node, lambda t: rclpy.spin_once(node, timeout_sec=t))
                end = time.monotonic() + warmup_s
                while time.monotonic() < end:
                    rclpy.spin_once(node, timeout_sec=0.05)
                recording["on"] = True
                t0 = time.monotonic()
                while time.monotonic() - t0 < duration_s:
                    rclpy.spin_once(node, timeout_sec=0.05)
                wall = time.monotonic() - t0
                recording["on"] = False
                node.destroy_node()
        finally:
            rclpy.try_shutdown()
            if emu.poll() is None:
                os.killpg(emu.pid, signal.SIGTERM)
            emu.wait(10)
            ticks = json.loads(emu_figures.read_text())["ticks"] if emu_figures.is_file() else {}
    up = [s for s in states if s.link_up]
    if len(up) < 2:
        raise RuntimeError("no samples from the rig during the run")
    first, last = up[0], up[-1]
    frames = last.frames - first.frames
    commands = (last.last_command_seq - first.last_command_seq) & 0xFFFF
    rtts, receipts, seen = [], [], None
    for s in up:
        if s.last_command_seq != seen:
            seen = s.last_command_seq
            if s.round_trip == s.round_trip:
                rtts.append(s.round_trip)
                receipts.append(s.round_trip_receipt)
    rt = np.array(rtts) if rtts else np.array([float("nan")])
    rr = np.array(receipts) if receipts else np.array([float("nan")])
    # the MCU's clock says how long the samples took (this observer may take the last ones late)
    fps = frames / max((last.mcu_time_us - first.mcu_time_us) & 0xFFFFFFFF, 1) * 1e6
    up_bits = fps * proto.FRAME_BYTES[proto.SAMPLE] * 10
    down_bits = commands / wall * proto.FRAME_BYTES[proto.COMMAND] * 10
    figures = {"duration_s": wall, "frames_per_s": fps, "lost_frames": last.lost_frames - first.lost_frames,
               "crc_errors": last.crc_errors - first.crc_errors, "mcu_resets": last.mcu_resets - first.mcu_resets,
               "watchdog_trips": last.watchdog_trips - first.watchdog_trips,
               "round_trip_p50_s": float(np.percentile(rt, 50)), "round_trip_p99_s": float(np.percentile(rt, 99)),
               "round_trip_max_s": float(rt.max()), "round_trips": len(rtts),
               "round_trip_receipt_p50_s": float(np.percentile(rr, 50)),
               "round_trip_receipt_p99_s": float(np.percentile(rr, 99)),
               "link_utilisation": max(up_bits, down_bits) / baud,
               "link_utilisation_mcu_to_host": up_bits / baud, "link_utilisation_host_to_mcu": down_bits / baud,
               "baud": baud, "period_s": period_s,
               # the emulator's own loop (a board's timer never misses; this process can)
               "emulator_ticks": ticks.get("ticks", 0), "emulator_periods_lost": ticks.get("lost", 0),
               "emulator_ticks_late": ticks.get("late", 0), "emulator_tick_p99_s": ticks.get("p99_s", float("nan")),
               "pty_round_trip_p50_s": floor["p50_s"], "pty_round_trip_p99_s": floor["p99_s"],
               "round_trip_floor_p99_s": floor["p99_s"] + period_s,
               # the targets, judged in the same run
               "lost_frames_target_met": last.lost_frames - first.lost_frames == 0,
               "round_trip_p99_target_met": float(np.percentile(rt, 99)) <= 2e-3,
               "link_utilisation_target_met": max(up_bits, down_bits) / baud <= 0.5}
    if as_json:
        print(json.dumps(figures))
        return 0
    f = figures
    print(f"rig link over the MCU emulator (its firmware in C), {wall:.1f} s at a {period_s * 1e3:g} ms period, "
          f"{baud} baud:")
    print(f"  {f['frames_per_s']:.1f} frames/s, {f['lost_frames']} lost, {f['crc_errors']} CRC errors, "
          f"{f['mcu_resets']} MCU resets, {f['watchdog_trips']} watchdog trips")
    print(f"  round trip (command -> the sample reporting it applied), {len(rtts)} commands: "
          f"p50 {f['round_trip_p50_s'] * 1e3:.2f} ms, p99 {f['round_trip_p99_s'] * 1e3:.2f} ms, "
          f"max {f['round_trip_max_s'] * 1e3:.2f} ms")
    print(f"  the same to the samples' arrival on this host (adds the host's scheduling of its reader): "
          f"p50 {f['round_trip_receipt_p50_s'] * 1e3:.2f} ms, p99 {f['round_trip_receipt_p99_s'] * 1e3:.2f} ms")
    print(f"  its floor: a period ({period_s * 1e3:g} ms, the MCU applies at its next tick) + the pty alone "
          f"(p50 {f['pty_round_trip_p50_s'] * 1e6:.0f} us, p99 {f['pty_round_trip_p99_s'] * 1e6:.0f} us) = "
          f"{f['round_trip_floor_p99_s'] * 1e3:.2f} ms")
    print(f"  the emulator's own loop (whole run): {f['emulator_ticks']} ticks, {f['emulator_periods_lost']} periods "
          f"lost, {f['emulator_ticks_late']} ticks late, lateness p99 {f['emulator_tick_p99_s'] * 1e6:.0f} us")
    print(f"  link utilisation {f['link_utilisation'] * 100:.1f} % (MCU -> host "
          f"{f['link_utilisation_mcu_to_host'] * 100:.1f} %, host -> MCU {f['link_utilisation_host_to_mcu'] * 100:.1f} %)")
    print(f"  targets: 0 lost {'yes' if f['lost_frames_target_met'] else 'NO'}; p99 <= 2 ms "
          f"{'yes' if f['round_trip_p99_target_met'] else 'NO'}; utilisation <= 50 % "
          f"{'yes' if f['link_utilisation_target_met'] else 'NO'}")
    return 0
