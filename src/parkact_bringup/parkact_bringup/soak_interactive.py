"""``parkact soak --interactive``: the default stack as people use it, for minutes.

The stack runs as ``parkact up`` starts it (paced lockstep, or ``realtime``); beside it a churn
process starts and leaves an rclpy process every second, as the ``ros2`` tools do
(:mod:`parkact_bringup.churn`), and busy processes load the cores (one under SCHED_FIFO where
permitted, :mod:`parkact_common.load`). A driver sends a Shift goal every
``shift_every_s`` of actuator time, alternating not-P and P, as ``ros2 action send_goal``
would, and judges each against the spec in ``config/soak.yaml`` (``interactive``).

Counted: latched faults (from ``/parkact/status``), command-watchdog trips (the plant's
``/diagnostics``), shifts out of spec or lost. In real time each fault is reported with what
the real-time loop says held it up (its missed periods by cause) and the churn visitor that
was joining the graph then.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import yaml

from parkact_common.codes import Gear, State, fault_names
from parkact_common.config import config_path
from parkact_common.load import busy
from parkact_common.parent import child_env
from parkact_ros.node_main import stop_signals_interrupt


def load_cfg() -> dict:
    return yaml.safe_load(config_path("soak.yaml").read_text())["interactive"]


class Driver:
    """The soak's ROS side: Shift goals, the status, the plant's and controller's diagnostics."""

    def __init__(self, node):
        from diagnostic_msgs.msg import DiagnosticArray
        from parkact_msgs.action import Shift
        from parkact_msgs.msg import ActuatorStatus
        from rclpy.action import ActionClient

        from parkact_ros.qos import DIAGNOSTICS_QOS, STATUS_QOS, stamp_to_s
        self.node = node
        self.Shift = Shift
        self.stamp_to_s = stamp_to_s
        self.status = None
        self.faults_seen: list[dict] = []
        self.diag: dict[str, dict] = {}
        node.create_subscription(ActuatorStatus, "/parkact/status", self.on_status, STATUS_QOS)
        node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diag, DIAGNOSTICS_QOS)
        self.client = ActionClient(node, Shift, "/parkact/shift")
        from std_srvs.srv import Trigger
        self.Trigger = Trigger
        self.cli_reset = node.create_client(Trigger, "/parkact/controller/reset")
        self.resets = 0
        self.retries = 0

    def wait_ready(self, timeout_s: float) -> bool:
        """Until READY; a latched fault (counted when it came) is reset as a user would."""
        from parkact_ros.services import call_service
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            st = self.status
            if st is not None and st.state == State.READY:
                return True
            if st is not None and st.state == State.FAULT:
                call_service(self.cli_reset, self.Trigger.Request(), self.spin, 5.0)
                self.resets += 1
                t_reset = time.monotonic()
                while time.monotonic() - t_reset < 0.5 and self.status.state == State.FAULT:
                    self.spin(0.02)
            self.spin(0.05)
        return False

    def on_status(self, msg):
        if msg.faults and (not self.faults_seen or self.faults_seen[-1]["faults"] != msg.faults):
            self.faults_seen.append({"t_s": self.stamp_to_s(msg.header.stamp), "wall": time.time(),
                                     "faults": msg.faults, "names": fault_names(msg.faults), "message": msg.message})
        self.status = msg

    def on_diag(self, msg):
        for s in msg.status:
            self.diag[s.name] = {kv.key: kv.value for kv in s.values}

    def spin(self, t):
        import rclpy
        rclpy.spin_once(self.node, timeout_sec=t)

    def shift(self, gear: int, timeout_s: float, retries: int = 3) -> dict:
        """One Shift goal, as ``ros2 action send_goal`` would send it; a goal rejected is sent
        again after 0.1 s up to ``retries`` times, as a user would (the selector may not have
        seen the READY this driver saw a moment before: both read the status over DDS)."""
        import rclpy
        for attempt in range(retries + 1):
            fut = self.client.send_goal_async(self.Shift.Goal(gear=int(gear)))
            rclpy.spin_until_future_complete(self.node, fut, timeout_sec=timeout_s)
            handle = fut.result()
            if handle is not None and handle.accepted:
                break
            if handle is None or attempt == retries:
                return {"gear": Gear(gear).name, "answer": "no answer" if handle is None else "rejected"}
            self.retries += 1
            t_end = time.monotonic() + 0.1
            while time.monotonic() < t_end:
                self.spin(0.02)
        res = handle.get_result_async()
        rclpy.spin_until_future_complete(self.node, res, timeout_sec=timeout_s)
        if res.result() is None:
            return {"gear": Gear(gear).name, "answer": "no result"}
        r = res.result().result
        return {"gear": Gear(gear).name, "answer": "done", "success": r.success, "duration_s": r.duration,
                "position_m": r.position, "message": r.message}


def run_interactive(minutes: float, timing: str = "lockstep", real_time_factor: float | None = None,
                    log_dir: Path | None = None, busy_processes: int | None = None, progress=None,
                    cfg: dict | None = None) -> dict:
    """Run the soak (rclpy initialised by the caller); returns the figures."""
    import rclpy

    from parkact_controller.params import load_controller_params
    from .stack import Stack
    cfg = cfg or load_cfg()
    ctl = load_controller_params()
    targets = {Gear.NOT_P: ctl.not_p_m, Gear.P: ctl.p_m}
    n_busy = int(cfg["busy_processes"] if busy_processes is None else busy_processes)
    log_dir = Path(log_dir) if log_dir else None
    figures_file = (log_dir / "plant-loop.json") if log_dir else None
    over = {"plant": {"node": {"loop_figures_file": str(figures_file)}}} if figures_file else {}
    stack = Stack(timing=timing, log_dir=log_dir, real_time_factor=real_time_factor, overrides=over)
    node = rclpy.create_node("parkact_soak_driver")
    drv = Driver(node)
    shifts: list[dict] = []
    churn = None
    churn_counts = {}
    load_notes = []
    interrupted = False
    wall0 = time.monotonic()
    actuator_span = []                         # actuator time at the first goal and at the end

    with stop_signals_interrupt():
        try:
            stack.start()
            stack.bring_up(node, drv.spin)
            if not drv.client.wait_for_server(timeout_sec=30):
                raise RuntimeError("no /parkact/shift action server")
            if not drv.wait_ready(30.0):
                raise RuntimeError(f"the stack is not READY after 30 s: {drv.status and drv.status.message}")
            with busy(n_busy, int(cfg["busy_fifo_priority"])) as notes:
                load_notes = notes
                churn = subprocess.Popen([sys.executable, "-m", "parkact_bringup.churn", "--every",
                                          str(float(cfg["churn_every_s"]))], stdout=subprocess.PIPE, text=True,
                                         env=child_env())
                end = time.monotonic() + 60.0 * minutes
                gear = Gear.NOT_P
                next_progress = time.monotonic()
                actuator_span.append(drv.stamp_to_s(drv.status.header.stamp))
                while time.monotonic() < end and not interrupted:
                    t_start = drv.stamp_to_s(drv.status.header.stamp)
                    r = drv.shift(gear, float(cfg["goal_timeout_s"]))
                    r["requested_at_s"] = t_start
                    if r.get("answer") == "done":
                        r["final_error_m"] = abs(r["position_m"] - targets[gear])
                    shifts.append(r)
                    gear = Gear.P if gear == Gear.NOT_P else Gear.NOT_P
                    if drv.status.state != State.READY and not drv.wait_ready(10.0):
                        raise RuntimeError(f"the stack stays out of READY: {drv.status.message}")
                    # the next goal a shift period of actuator time after this one was asked for
                    while (drv.stamp_to_s(drv.status.header.stamp) - t_start < float(cfg["shift_every_s"])
                           and time.monotonic() < end):
                        drv.spin(0.02)
                    stack.check_alive()
                    if progress and time.monotonic() >= next_progress:
                        progress(len(shifts), drv)
                        next_progress += 30.0
            actuator_span.append(drv.stamp_to_s(drv.status.header.stamp))
            for _ in range(40):                    # the last diagnostics (1 Hz)
                drv.spin(0.05)
        except KeyboardInterrupt:
            interrupted = True                     # the figures so far are still the run's
        finally:
            if churn is not None:
                # (the busy processes are gone: a starved churn process can now say how it went)
                churn.terminate()
                try:
                    out, _ = churn.communicate(timeout=30)
                    churn_counts = json.loads(out.strip().splitlines()[-1]) if out.strip() else {}
                except (subprocess.TimeoutExpired, ValueError):
                    churn.kill()
                    churn.wait(10)
            codes = stack.stop()
            node.destroy_node()
    return summarise(cfg, timing, shifts, drv, churn_counts, load_notes, codes, time.monotonic() - wall0,
                     figures_file, log_dir) | {
        "interrupted": interrupted,
        # how far the actuator's own time went while goals were sent (a goal every shift_every_s
        # of it): on a loaded machine paced lockstep runs behind the wall, and fewer goals fit
        "actuator_s": actuator_span[1] - actuator_span[0] if len(actuator_span) == 2 else None}


def _out_of_spec(cfg, s) -> str:
    if s.get("answer") != "done":
        return s.get("answer", "lost")
    if not s["success"]:
        return s["message"]
    if math.isnan(s["duration_s"]):
        # (the goal ended at a READY entered after it, every status of its shift unseen)
        return "untimed: the selector saw none of the shift's statuses"
    if s["duration_s"] > float(cfg["shift_max_s"]):
        return f"took {s['duration_s'] * 1e3:.1f} ms > {float(cfg['shift_max_s']) * 1e3:.0f} ms"
    if s["final_error_m"] > float(cfg["final_error_max_m"]):
        return f"final error {s['final_error_m'] * 1e6:.1f} um > {float(cfg['final_error_max_m']) * 1e6:.0f} um"
    return ""


def _warnings(log_dir: Path) -> list[tuple[float, str, str]]:
    """``(wall time, node, text)`` of every WARN and ERROR line in the nodes' logs."""
    import re
    line = re.compile(r"\[(WARN|ERROR)\] \[(\d+\.\d+)\] \[(\w+)\]: (.*)")
    out = []
    for name in ("plant", "controller", "selector"):
        path = log_dir / f"{name}.log"
        if path.exists():
            for m in line.finditer(path.read_text(errors="replace")):
                out.append((float(m.group(2)), m.group(3), m.group(4)))
    return sorted(out)


def summarise(cfg, timing, shifts, drv, churn_counts, load_notes, codes, wall_s, figures_file, log_dir) -> dict:
    import numpy as np
    bad = [dict(s, why=w) for s in shifts if (w := _out_of_spec(cfg, s))]
    done = [s for s in shifts if s.get("answer") == "done" and s["success"]]
    dur = np.asarray([s["duration_s"] for s in done if s["duration_s"] > 0.0])
    err = np.asarray([s["final_error_m"] for s in done])
    plant = drv.diag.get("parkact/plant", {})
    loop = json.loads(figures_file.read_text()) if figures_file and figures_file.exists() else None
    faults = drv.faults_seen
    logged = _warnings(log_dir) if log_dir else []
    for f in faults:
        # what the nodes said in the second before (a plant watchdog trip: the commands stopped
        # coming; a stale sample), and the cause the real-time loop gives for its missed periods
        f["preceding"] = [f"{name}: {text}" for t, name, text in logged if f["wall"] - 1.0 <= t <= f["wall"]][-5:]
        if timing == "realtime" and loop is not None:
            f["loop_missed_by_cause"] = loop.get("missed_by_cause", {})
    return {
        "timing": timing, "wall_s": wall_s, "shifts": len(shifts), "shifts_in_spec": len(shifts) - len(bad),
        "shifts_out_of_spec": bad[:20], "latched_faults": len(faults), "faults": faults[:20],
        "watchdog_trips": int(plant.get("watchdog_trips", -1)), "resets": drv.resets, "goal_retries": drv.retries,
        "shift_duration_p50_s": float(np.percentile(dur, 50)) if len(dur) else None,
        "shift_duration_max_s": float(dur.max()) if len(dur) else None,
        "final_error_max_m": float(err.max()) if len(err) else None,
        "pacing": {k: plant.get(k) for k in ("real_time_factor", "achieved_real_time_factor", "pacing_slips",
                                                "pacing_slipped_s") if k in plant},
        "realtime_loop": loop, "churn": churn_counts, "load": load_notes, "node_exit_codes": codes,
        "logs": str(log_dir) if log_dir else None,
        "ok": not bad and not faults and int(plant.get("watchdog_trips", 0)) == 0 and all(c == 0 for c in codes.values()),
    }
