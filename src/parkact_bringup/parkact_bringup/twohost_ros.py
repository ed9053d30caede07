"""The stack split across two hosts (``parkact twohost``): run inside the controller's host.

``parkact twohost`` makes the hosts (:mod:`.netns`) and runs this inside the "ctl" host,
where the controller, the selector and this driver run; the plant (and a recorder of its
ground truth) run on the "plant" host, reached only over the veth link:

1. the demo scenario in lockstep across the link, checked like ``parkact demo``;
2. in real time: spring loading, a shift to not-P, the link cut mid-shift. The controller
   must latch MEASUREMENT_TIMEOUT and the plant's command watchdog turn the bridge off
   (seen in the plant host's own recording, since nothing crosses the cut link); then the
   link restored, the controller reset, and a shift to not-P must succeed again.
"""
from __future__ import annotations

import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from parkact_msgs.msg import ActuatorStatus, GearRequest, PlantState
from std_srvs.srv import Trigger

from parkact_common.codes import FaultBit, Gear, State, fault_names
from parkact_controller.params import load_controller_node_params
from parkact_plant.params import load_plant_node_params
from parkact_ros.qos import CONTROL_QOS, REQUEST_QOS, STATUS_QOS, stamp_to_s
from parkact_ros.services import call_service

from .netns import TwoHosts
from parkact_bringup.scenario_node import recorder_counts
from .stack import Stack


def placement(net: TwoHosts, record: bool = False) -> dict:
    p = {"plant": (net.plant.prefix(), net.env(net.plant)),
         "controller": ([], net.env(net.ctl)), "selector": ([], net.env(net.ctl))}
    if record:
        p["recorder"] = (net.plant.prefix(), net.env(net.plant))
    return p


def run_demo(net: TwoHosts, log_dir: Path) -> dict:
    """The demo scenario in lockstep, the plant across the link."""
    from parkact_sim.scenario import load_scenario
    from parkact_bringup.scenario_node import ScenarioRunner
    sc = load_scenario("demo")
    stack = Stack(timing="lockstep", overrides={"plant": sc.plant, "controller": sc.controller},
                  log_dir=log_dir / "demo", placement=placement(net), real_time_factor=0.0)
    (log_dir / "demo").mkdir(parents=True, exist_ok=True)
    runner = None
    t0 = time.monotonic()
    try:
        stack.start()
        runner = ScenarioRunner(sc.events, sc.duration_s, name="parkact_twohost_demo")
        runner.wait_ready(stack, timeout_s=40.0)
        runner.run(wall_timeout_s=120.0)
        tr = runner.trace_array()
        states = [s[1] for s in runner.status_log]
        t_notp = next((s[0] for s in runner.status_log if s[1] == State.READY and s[2] == Gear.NOT_P), None)
        return {"ok": bool(State.EMERGENCY in states and t_notp is not None and abs(tr["cable"][-1]) <= 0.1e-3
                           and tr["latched"].any()),
                "reached_not_p_at_s": t_notp, "final_state": State(runner.status.state).name,
                "final_cable_m": float(tr["cable"][-1]), "samples": int(len(tr["t"])),
                "wall_s": time.monotonic() - t0}
    finally:
        stack.stop()
        if runner is not None:
            runner.destroy_node()


class _Probe:
    def __init__(self, node):
        self.node = node
        self.status: ActuatorStatus | None = None
        self.state: PlantState | None = None
        node.create_subscription(ActuatorStatus, "/parkact/status", self._on_status, STATUS_QOS)
        # the newest sample only: a queue of 1 kHz truth would make the probe act on old news
        node.create_subscription(PlantState, "/parkact/plant/state", self._on_state, CONTROL_QOS)
        self.pub = node.create_publisher(GearRequest, "/parkact/gear_request", REQUEST_QOS)
        self.reset = node.create_client(Trigger, "/parkact/controller/reset")
        self.plant_diag: dict[str, str] = {}
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.recorder = node.create_client(Trigger, "/parkact/recorder/status")

    def _on_status(self, msg):
        self.status = msg

    def _on_state(self, msg):
        self.state = msg

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name == "parkact/plant":
                self.plant_diag = {kv.key: kv.value for kv in st.values}

    def spin_until(self, cond, timeout_s: float, what: str):
        import rclpy
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            rclpy.spin_once(self.node, timeout_sec=0.005)
            if cond():
                return time.monotonic()
        st = self.status
        raise TimeoutError(f"{what}: not within {timeout_s:.0f} s (status: "
                           f"{'none' if st is None else State(st.state).name + ' ' + fault_names(st.faults)})")

    def call(self, client, timeout_s: float, what: str):
        import rclpy
        resp = call_service(client, Trigger.Request(), lambda t: rclpy.spin_once(self.node, timeout_sec=t), timeout_s)
        if resp is None:
            raise TimeoutError(f"{what}: no answer within {timeout_s:.0f} s")
        return resp

    def request(self, gear: Gear):
        msg = GearRequest()
        msg.gear = int(gear)
        msg.source = "twohost"
        self.pub.publish(msg)

    def asking(self, gear: Gear, done):
        """A condition that asks for ``gear`` until the controller takes it, then waits for
        ``done``: the selector judges by the controller's status as it last saw it, which may
        still say spring loading for a moment, and refuses."""
        asked = [0.0]

        def cond():
            if self.status.target_gear != gear and time.monotonic() - asked[0] > 0.5:
                self.request(gear)
                asked[0] = time.monotonic()
            return done()
        return cond

    def state_stamp_s(self) -> float:
        return stamp_to_s(self.state.header.stamp) if self.state is not None else 0.0

    def ready_in(self, gear: Gear) -> bool:
        st = self.status
        return st is not None and st.state == State.READY and st.gear == gear and st.spring_loaded and not st.faults


def run_partition(net: TwoHosts, log_dir: Path, timing: str = "lockstep", loop_reliability: str = "reliable") -> dict:
    """The link cut mid-shift, then restored and the controller reset.

    ``lockstep`` (default): the plant waits for commands, and once none come steps on every
    ``lockstep_idle_s`` of wall time (the world goes on), so its watchdog runs on plant time:
    the outcome does not depend on how busy the machine is. ``realtime``: the real thing; on
    a 2-core machine shared with the test's other processes, command round trips of 20 ms and
    more happen now and then, and the plant's watchdog then rightly cuts the drive.
    """
    import rclpy

    from parkact_bag.reader import iter_topic, read_bag
    cfg = net.cfg["partition"]
    plant_node = load_plant_node_params()
    ctl_node = load_controller_node_params()
    watchdog_s = plant_node.watchdog.command_timeout_s
    (log_dir / "partition").mkdir(parents=True, exist_ok=True)
    bag_path = log_dir / "partition" / "plant_host.mcap"
    over = {"plant": {"node": {"loop_reliability": loop_reliability}},
            "controller": {"node": {"loop_reliability": loop_reliability}}}
    if timing == "lockstep":
        over["plant"]["node"]["lockstep_idle_s"] = cfg["lockstep_idle_s"]
    stack = Stack(timing=timing, log_dir=log_dir / "partition", record=bag_path, placement=placement(net, True),
                  record_topics=["/parkact/plant/state"], overrides=over, real_time_factor=0.0)
    out: dict = {"timing": timing, "loop_reliability": loop_reliability, "controller_watchdog_s": float(
        ctl_node.measurement_stale_wall_s if timing == "lockstep" else ctl_node.realtime_measurement_stale_wall_s)}
    node = rclpy.create_node("parkact_twohost_probe")
    probe = _Probe(node)
    try:
        stack.start()
        stack.bring_up(node, lambda t: rclpy.spin_once(node, timeout_sec=t), timeout_s=40.0)
        probe.spin_until(lambda: probe.recorder.service_is_ready() and probe.pub.get_subscription_count() > 0,
                         40.0, "the stack across the link")
        # the plant host's recorder must be writing the truth before anything happens
        counts = {}

        def recording():
            resp = probe.call(probe.recorder, 5.0, "the recorder's status")
            counts.update(recorder_counts(resp.message))
            return counts.get("/parkact/plant/state", 0) > 0
        probe.spin_until(recording, 20.0, "the plant host's recorder writing /parkact/plant/state")
        probe.spin_until(lambda: probe.ready_in(Gear.P) and probe.state is not None, 20.0,
                         "spring loaded, READY in P, the plant's truth seen across the link")
        # the controller's status is local to this host (the plant's truth is not, and may lag)
        probe.spin_until(probe.asking(Gear.NOT_P, lambda: probe.status.state == State.SHIFTING), 10.0,
                         "the shift to not-P under way")
        # by the plant's own truth, not by wall time: how far a lockstep run gets in a given
        # wall time depends on the machine
        probe.spin_until(lambda: probe.state is not None and probe.state.cable_position >= cfg["cut_at_cable_m"],
                         10.0, f"the cable {cfg['cut_at_cable_m'] * 1e3:g} mm out of P")
        t_cut = time.monotonic()
        # the plant stamps its samples with the system clock (real time) or its own time
        out["cut_wall_s"] = time.time() if timing == "realtime" else probe.state_stamp_s()
        net.link(False)
        t_det = probe.spin_until(lambda: probe.status.faults & FaultBit.MEASUREMENT_TIMEOUT, 10.0,
                                 "the controller's measurement timeout")
        out["controller_detect_s"] = t_det - t_cut
        out["controller_state"] = State(probe.status.state).name
        out["controller_voltage_v"] = probe.status.voltage
        outage_s = max(cfg["outage_s"], out["controller_watchdog_s"] + 0.5)
        probe.spin_until(lambda: time.monotonic() - t_cut >= outage_s, outage_s + 1.0, "outage")
        net.link(True)
        t_up = time.monotonic()
        # the plant's truth crossing the link again: the two hosts see each other
        seen = probe.state.header.stamp
        probe.spin_until(lambda: probe.state.header.stamp != seen and probe.reset.service_is_ready(), 30.0,
                         "the plant seen again over the restored link")
        out["rediscovery_s"] = time.monotonic() - t_up
        probe.call(probe.reset, 10.0, "the controller reset")
        probe.spin_until(lambda: probe.ready_in(Gear.P), 20.0, "READY in P again after the reset")
        probe.spin_until(probe.asking(Gear.NOT_P, lambda: probe.ready_in(Gear.NOT_P)), 10.0,
                         "not-P reached after recovery")
        out["recovered"] = True
        # what the reliable writer re-sent once the link was up: commands older than the plant's
        # watchdog, ignored (counted on its diagnostics, which come once a second)
        probe.plant_diag = {}
        probe.spin_until(lambda: "stale_commands" in probe.plant_diag, 5.0, "the plant's diagnostics")
        out["plant_stale_commands"] = int(probe.plant_diag["stale_commands"])
        out["plant_bad_commands"] = int(probe.plant_diag["bad_commands"])
    finally:
        stack.stop()
        node.destroy_node()
    # the plant host's own record of the outage: the motor no longer driven once commands stopped
    bag = read_bag(bag_path, ["/parkact/plant/state"])
    period_s = plant_node.control_period_s
    fields = ("header", "bridge_enabled", "motor_voltage", "command_age", "cable_position")
    rows = [(stamp_to_s(v.header.stamp), v.bridge_enabled and v.motor_voltage != 0.0, v.command_age,
             v.cable_position, v.bridge_enabled) for _, v in iter_topic(bag, "/parkact/plant/state", fields)]
    after = [r for r in rows if r[0] >= out["cut_wall_s"]]
    # the samples of the outage: commands older than the watchdog
    stale = [k for k, r in enumerate(after) if r[2] > watchdog_s + period_s + 1e-9]
    if after:
        out["cable_at_cut_m"] = float(after[0][3])
    if stale:
        first = after[stale[0]]
        stopped = next((after[k] for k in stale if not after[k][1]), None)
        out["plant_driven_while_stale"] = any(after[k][1] for k in stale)
        out["plant_stopped_after_last_command_s"] = None if stopped is None else float(stopped[2]) - period_s
        out["plant_bridge_open_after_s"] = next((float(after[k][2]) - period_s for k in stale if not after[k][4]), None)
        # how long the outage was on the plant's own clock (its oldest command's age): a lockstep
        # plant steps on lockstep_idle_s of wall time while cut off, so on a starved machine a
        # 5 s outage was 0.08 s of plant time, too short for the watchdog's brake to end
        out["plant_outage_s"] = float(max(after[k][2] for k in stale)) - period_s
        # over the outage only (the commands stale), not the recovery's own shift after it
        outage = [after[k] for k in stale if stopped is not None and after[k][0] >= stopped[0]]
        out["cable_travel_after_stop_m"] = (None if not outage else float(max(r[3] for r in outage) - stopped[3]))
        out["first_stale_age_s"] = float(first[2])
        if out["plant_stopped_after_last_command_s"] is None or \
                out["plant_stopped_after_last_command_s"] > watchdog_s + period_s + 1e-9:
            k0 = stale[0]
            out["samples_at_watchdog"] = after[max(0, k0 - 3):k0 + 12]     # what a failure looked like
    out["plant_watchdog_s"] = watchdog_s
    out["ok"] = bool(out.get("recovered") and out["controller_state"] == "FAULT" and out["controller_voltage_v"] == 0.0
                     and stale and not out["plant_driven_while_stale"]
                     and out["plant_stopped_after_last_command_s"] is not None
                     and out["plant_stopped_after_last_command_s"] <= watchdog_s + period_s + 1e-9)
    return out


def run_inside(plant_pid: int, ctl_pid: int, logs: Path, skip_demo: bool, timing: str,
               loop_reliability: str = "reliable") -> dict:
    """The demo and the partition, from inside the controller's namespace (rclpy there)."""
    import rclpy
    net = TwoHosts.attach(plant_pid, ctl_pid)
    rclpy.init()
    result = {"logs": str(logs)}
    try:
        if not skip_demo:
            result["demo"] = run_demo(net, logs)
        result["partition"] = run_partition(net, logs, timing, loop_reliability)
    except (TimeoutError, RuntimeError) as exc:
        result["error"] = str(exc)
    finally:
        rclpy.try_shutdown()
    p = result.get("partition", {})
    result["ok"] = bool("error" not in result and p.get("ok") and result.get("demo", {"ok": True})["ok"])
    return result


def main(argv=None) -> int:
    """``python -m parkact_bringup.twohost_ros PLANT_PID CTL_PID [--logs DIR] [--skip-demo] [--realtime]``,
    run inside the controller's namespace by ``parkact twohost``: prints the result as JSON."""
    import argparse
    import json
    import tempfile
    ap = argparse.ArgumentParser(prog="python -m parkact_bringup.twohost_ros")
    ap.add_argument("plant_pid", type=int)
    ap.add_argument("ctl_pid", type=int)
    ap.add_argument("--logs")
    ap.add_argument("--skip-demo", action="store_true")
    ap.add_argument("--realtime", action="store_true")
    ap.add_argument("--loop-qos", choices=("reliable", "best_effort"), default="reliable")
    args = ap.parse_args(argv)
    logs = Path(args.logs) if args.logs else Path(tempfile.mkdtemp(prefix="parkact-twohost-"))
    result = run_inside(args.plant_pid, args.ctl_pid, logs, args.skip_demo, "realtime" if args.realtime else "lockstep",
                        args.loop_qos)
    print(json.dumps(result))
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    import sys
    sys.exit(main())
