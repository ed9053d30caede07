"""Run a scenario against a running stack over ROS: the ``sim`` / ``demo`` driver.

The runner is a node of its own. It hands every scenario event over before the lockstep
starts, stamped with the event's time: the controller applies gear commands and the plant
applies faults exactly then, so a lockstep run repeats exactly however loaded the machine is
(sending them "just in time" made the result depend on how far behind the runner was).
It records the plant's ground truth and the controller's status for the summary.
"""
from __future__ import annotations

import time

import numpy as np
import yaml
from parkact_msgs.msg import ActuatorStatus, Current, GearRequest, PlantState, SelectorDecision, VehicleState
from sensor_msgs.msg import JointState
from parkact_msgs.srv import InjectFault, SetSupply
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_srvs.srv import Trigger

from parkact_common.codes import Gear, State, fault_names
from parkact_common.config import config_path
from parkact_ros.qos import DECISION_QOS, REQUEST_QOS, STATUS_QOS, TRUTH_QOS, s_to_stamp, stamp_to_s
from parkact_ros.services import call_service
from parkact_ros.hot_path import drain
from parkact_ros.wire import decode_current, decode_joint_position, header_stamp_s

from parkact_plant.plant import Fault

from parkact_sim.closed_loop import Event
from parkact_selector.shift_goal import entered_at_s

from .client_ros import decision_number

TRACE_FIELDS = ("t", "cable", "runner", "current", "voltage", "latched", "bridge", "command_age")


def recorder_counts(message: str) -> dict[str, int]:
    """The recorder's status answer: ``topic=messages written,...``."""
    out = {}
    for item in filter(None, message.split(",")):
        topic, _, n = item.partition("=")
        out[topic] = int(n or 0)
    return out


class ScenarioRunner(Node):
    """``wall_clock``: the plant keeps wall time (``--realtime``, a rig): the run's time 0
    (``origin_s``) is set a lead ahead, the requests are handed over stamped from it, and the
    plant is activated when it comes: each takes effect on its stamp, whenever this runner gets
    to run. ``rig``: the
    plant is the real one: no ground truth, no fault service; the trace is what it measures."""

    def __init__(self, events: list[Event], duration_s: float, name="parkact_scenario", wall_clock: bool = False,
                 rig: bool = False):
        super().__init__(name)
        self.events = list(events)
        self.duration_s = duration_s
        self.rig = rig
        self.wall_clock = wall_clock or rig
        self.origin_s: float | None = None if self.wall_clock else 0.0
        self.t_s = 0.0
        self.samples = 0
        self.status: ActuatorStatus | None = None
        self.status_log: list[tuple[float, int, int, int, str]] = []
        self.log: list[tuple[float, str]] = []
        self.pub_req = self.create_publisher(GearRequest, "/parkact/gear_request", REQUEST_QOS)
        # vehicle events, and then the gear requests too, go out live at their time (module doc)
        has_vehicle = any(ev.kind == "vehicle" for ev in self.events)
        self.live = [ev for ev in self.events if ev.kind == "vehicle" or (has_vehicle and ev.kind == "gear")]
        self._vehicle: VehicleState | None = None
        self._vehicle_sent = 0.0
        if has_vehicle:
            from parkact_selector.can_codec import load_dbc
            # the vehicle's signals come at their CAN frame's cycle (config/can/parkact.dbc)
            self.vehicle_period_s = load_dbc().get_message_by_name("VEHICLE_STATE").cycle_time * 1e-3
            self.pub_vehicle = self.create_publisher(VehicleState, "/parkact/vehicle", REQUEST_QOS)
        #: the selector's decisions: (time s of this run when heard, source, gear, accepted, reason,
        #: its number, :func:`decision_number`)
        self.decisions: list[tuple[float, str, int, bool, str, int]] = []
        # the selector's own counters: each decision carries how many came before it, so one that
        # never reaches this reader (or one from before this run, in the topic's history) is told apart
        self._decided_total = self._decided_base = 0
        self.create_subscription(SelectorDecision, "/parkact/selector/decision", self.on_decision, DECISION_QOS)
        self.cli_fault = self.create_client(InjectFault, "/parkact/plant/inject_fault")
        self.cli_supply = self.create_client(SetSupply, "/parkact/plant/set_supply")
        self.cli_reset = self.create_client(Trigger, "/parkact/controller/reset")
        # the truth is taken raw and decoded when read (``trace``): this observer then costs the
        # lockstep loop, whose two processes it shares two cores with, little
        self._raw_truth: list[bytes] = []
        self._trace: list[tuple] = []
        if rig:
            # a rig has no ground truth: the trace is its measurements (drive runner, current)
            self._raw_current: dict[float, float] = {}
            self._state_sub = self.create_subscription(JointState, "/parkact/position", self.on_state, TRUTH_QOS,
                                                       raw=True)
            self._current_sub = self.create_subscription(Current, "/parkact/current", self.on_current, TRUTH_QOS,
                                                         raw=True)
        else:
            self._state_sub = self.create_subscription(PlantState, "/parkact/plant/state", self.on_state,
                                                       TRUTH_QOS, raw=True)
        self.create_subscription(ActuatorStatus, "/parkact/status", self.on_status, STATUS_QOS)
        # one executor for the node's life: rclpy.spin_once(node) sets one up per call, too slow
        # for ~1000 messages/s of wall time
        self._spinner = SingleThreadedExecutor()
        self._spinner.add_node(self)
        self._last_spin = 0.0
        self._last_truth = 0.0

    def spin_once(self, timeout_s: float):
        # while the truth flows it is taken in batches (drain) and the executor (which rebuilds
        # a wait set of every entity per call) runs every HOUSEKEEPING_S: waking for each 1 kHz
        # sample would make this observer as busy as the loop it watches
        n = drain([self._state_sub] + ([self._current_sub] if self.rig else []))
        now = time.monotonic()
        if n:
            self._last_truth = now
        if now - self._last_truth > self.IDLE_AFTER_S:
            self._spinner.spin_once(timeout_sec=timeout_s)      # nothing flows: wait for anything
            self._last_spin = now
            return
        if now - self._last_spin >= self.HOUSEKEEPING_S:
            self._spinner.spin_once(timeout_sec=0.0)
            self._last_spin = now
        time.sleep(min(timeout_s, self.BATCH_S))

    #: s: the truth is taken this often while it flows; the executor runs every HOUSEKEEPING_S;
    #: IDLE_AFTER_S without truth, spin_once waits in the executor instead
    BATCH_S, HOUSEKEEPING_S, IDLE_AFTER_S = 0.002, 0.005, 0.05

    def on_state(self, data: bytes):
        stamp = header_stamp_s(data)
        if self.origin_s is None:
            self.origin_s = stamp
        self.t_s = max(self.t_s, stamp - self.origin_s)
        self._raw_truth.append(data)
        self.samples += 1

    def on_decision(self, m: SelectorDecision) -> None:
        total = decision_number(m)
        self.decisions.append((self.t_s, m.source, m.gear, m.accepted, m.reason, total))
        self._decided_total = max(self._decided_total, total)

    def on_current(self, data: bytes):
        t, i, _ = decode_current(data)
        self._raw_current[t] = i

    @property
    def trace(self) -> list[tuple]:
        """Per truth sample (a rig: per measurement): ``TRACE_FIELDS``, time from ``origin_s``."""
        origin = self.origin_s or 0.0
        later = []
        newest_current = max(self._raw_current, default=-float("inf")) if self.rig else 0.0
        for data in self._raw_truth:
            if self.rig:
                t, x = decode_joint_position(data)
                if t not in self._raw_current and t > newest_current - 0.1:
                    later.append(data)                # its current may still be on the way
                    continue
                i = self._raw_current.pop(t, float("nan"))
                # the measured drive runner: the cable's position while latched (the rig cannot see the cable)
                self._trace.append((t - origin, x, x, i, float("nan"), True, True, float("nan")))
                continue
            msg = deserialize_message(data, PlantState)
            self._trace.append((stamp_to_s(msg.header.stamp) - origin, msg.cable_position, msg.drive_runner_position,
                                msg.motor_current, msg.motor_voltage, msg.latched, msg.bridge_enabled,
                                msg.command_age))
        self._raw_truth[:] = later
        return self._trace

    def on_status(self, msg: ActuatorStatus):
        self.status = msg
        key = (msg.state, msg.gear, msg.faults, msg.message)
        if not self.status_log or self.status_log[-1][1:] != key:
            t_s = stamp_to_s(msg.header.stamp)
            if not self.status_log or self.status_log[-1][1] != msg.state:
                # a new state is logged when it was entered (a starved subscriber loses the
                # status of the change itself: its depth is 10, and the 20 Hz statuses go on)
                t_s = entered_at_s(t_s, stamp_to_s(msg.state_since))
            self.status_log.append((t_s, *key))

    _LOOP = ("/parkact/position", "/parkact/current", "/parkact/motor_command", "/parkact/status",
             "/parkact/gear_request", "/parkact/gear_command")
    RECORDED = _LOOP + ("/parkact/plant/state", "/parkact/joint_states", "/clock")
    #: ... on a rig: no ground truth, no lockstep clock (waiting for them, a recorded rig run
    #: timed out before it started), and the link's own state
    RECORDED_RIG = _LOOP + ("/parkact/rig/state",)

    def wait_recorder(self, deadline: float) -> None:
        """Until the recorder subscribes to every topic of the run (before the clock starts)."""
        cli = self.create_client(Trigger, "/parkact/recorder/status")
        wanted = set(self.RECORDED_RIG if self.rig else self.RECORDED)
        resp = None
        while True:
            if time.monotonic() > deadline:
                if resp is None:
                    raise TimeoutError("the recorder did not answer on /parkact/recorder/status in time")
                missing = sorted(wanted - set(recorder_counts(resp.message)))
                raise TimeoutError(f"the recorder did not subscribe to {', '.join(missing)} in time (with a "
                                   f"publisher: {', '.join(t for t in missing if self.count_publishers(t)) or 'none'})")
            answer = call_service(cli, Trigger.Request(), self.spin_once, max(0.0, deadline - time.monotonic()))
            resp = answer or resp
            if answer is not None and wanted <= set(recorder_counts(answer.message)):
                return
            self.spin_once(0.1)

    def _selector_listens(self, stack) -> bool:
        """The stack's selector has subscribed to the gear requests. Any subscriber was taken
        before, and a recorder's is one: a recorded run then sent its first requests before the
        selector's reader matched, they were lost (the topic is volatile), none was confirmed,
        and the run waited out its deadline (CI at 2b5e7da, a recorded rig run: 0 of 4)."""
        if "selector" not in stack.procs:
            return self.pub_req.get_subscription_count() > 0
        name = stack.node_name("selector")
        return any(i.node_name == name for i in self.get_subscriptions_info_by_topic("/parkact/gear_request"))

    def wait_ready(self, stack, timeout_s: float = 60.0, recorder: bool = False) -> None:
        """Bring ``stack`` up with its plant inactive, hand every scenario event over, then
        activate the plant: its clock starts with every event in place."""
        deadline = time.monotonic() + timeout_s
        stack.bring_up(self, self.spin_once, activate_plant=False, timeout_s=timeout_s)
        if self.rig and any(ev.kind in ("fault", "supply") for ev in self.events):
            raise RuntimeError("this scenario injects plant faults or sets the supply: a rig takes neither "
                               "(run it on the simulated plant)")
        while time.monotonic() < deadline:
            self.spin_once(0.05)
            if (self._selector_listens(stack) and self.status is not None
                    and self.cli_reset.service_is_ready()
                    and (self.rig or (self.cli_fault.service_is_ready()
                                      and (self.cli_supply.service_is_ready()
                                           or not any(ev.kind == "supply" for ev in self.events))
                                      and self.count_publishers("/parkact/plant/state") > 0))):
                break
        else:
            waited = [what for what, ok in (
                ("the selector's subscription to /parkact/gear_request", self._selector_listens(stack)),
                ("the controller's status", self.status is not None),
                ("the controller's reset service", self.cli_reset.service_is_ready())) if not ok]
            if not self.rig:
                waited += [what for what, ok in (
                    ("the plant's fault service", self.cli_fault.service_is_ready()),
                    ("the plant's ground truth", self.count_publishers("/parkact/plant/state") > 0)) if not ok]
            raise TimeoutError(f"the stack did not come up within {timeout_s:.0f} s: no "
                               f"{', no '.join(waited) or 'plant supply service'}")
        if recorder:
            self.wait_recorder(deadline)
        if self.wall_clock:
            # the plant keeps the wall's time: t = 0 is set a lead ahead, the requests go out
            # stamped from it and the plant is activated when it comes (config/runner.yaml)
            cfg = yaml.safe_load(config_path("runner.yaml").read_text())["scenario_runner"]
            lead_s = float(cfg["wall_clock_start_lead_s"])
            self.origin_s = self.get_clock().now().nanoseconds * 1e-9 + lead_s
        # the request topics keep 10 samples per writer: with more in flight some would be
        # lost, so the gear requests go out with at most a few unconfirmed. In lockstep the
        # controller holds every one until the plant starts: confirmed, it is pending there. On
        # the wall clock the controller takes each as its time comes, and the selector refuses
        # what it must (a first request while the spring still loads): confirmed, it has the
        # selector's decision (counted as pending, the applied and the refused ones never
        # confirmed, and the run waited out its whole deadline)
        faults, sent = [], 0
        self._decided_base = self._decided_total          # (a decision from before this run)
        for ev in self.events:
            if ev in self.live:
                continue
            if ev.kind == "gear":
                while sent - self._confirmed_requests() >= 4:
                    if time.monotonic() > deadline:
                        raise TimeoutError(f"{self._confirmed_requests()} of the {sent} gear requests sent were "
                                           "confirmed (held by the controller, or decided by the selector on the "
                                           "wall clock): see the selector's log")
                    self.spin_once(0.01)
                sent += 1
            req = self.schedule(ev)
            if req is not None:
                faults.append(req)
        for req in faults:          # scheduling is idempotent in the plant: a lost answer is asked again
            client = self.cli_supply if isinstance(req, SetSupply.Request) else self.cli_fault
            resp = call_service(client, req, self.spin_once, max(0.0, deadline - time.monotonic()))
            if resp is None:
                raise TimeoutError("the plant did not acknowledge the scheduled faults")
            if not resp.success:
                raise RuntimeError(f"the plant refused a scheduled fault: {resp.message}")
        if self.wall_clock:
            late_s = self.get_clock().now().nanoseconds * 1e-9 - self.origin_s
            if late_s > 0.0:
                self.get_logger().warn(f"the requests were handed over {late_s:.3f} s after t = 0 (a busy machine): "
                                       "those the selector decided late take effect as they came")
            while self.get_clock().now().nanoseconds * 1e-9 < self.origin_s:
                self.spin_once(0.005)
            stack.activate_plant()
            while not self.samples:
                if time.monotonic() > deadline:
                    raise TimeoutError("no sample from the plant after its activation")
                self.spin_once(0.01)
            return
        # gear requests go selector -> controller: start only once the controller holds them all
        n_gear = sum(1 for ev in self.events if ev.kind == "gear" and ev not in self.live)
        while self.status is None or self.status.pending_requests < n_gear:
            if time.monotonic() > deadline:
                held = self.status.pending_requests if self.status else 0
                raise TimeoutError(f"the controller holds {held} of the {n_gear} scheduled gear requests "
                                   "(refused by the selector? see its log)")
            self.spin_once(0.05)
        stack.activate_plant()

    def _confirmed_requests(self) -> int:
        if self.wall_clock:
            return self._decided_total - self._decided_base
        return self.status.pending_requests if self.status is not None else 0

    def schedule(self, ev: Event):
        """Publish a gear request; a fault becomes the InjectFault request returned (the caller
        sends it and waits for the plant's answer)."""
        if ev.kind == "gear":
            msg = GearRequest()
            s_to_stamp(ev.t_s + (self.origin_s or 0.0), msg.header.stamp)
            msg.gear = ev.value
            msg.source = "scenario"
            self.pub_req.publish(msg)
            self.log.append((ev.t_s, f"request {Gear(ev.value).name}"))
        elif ev.kind == "fault":
            req = InjectFault.Request()
            req.fault = ev.value
            req.at_time_s = ev.t_s
            self.log.append((ev.t_s, f"fault {Fault(ev.value).name.lower()}"))
            return req
        elif ev.kind == "supply":
            req = SetSupply.Request()
            req.voltage_v, req.at_time_s, req.ramp_s = float(ev.value), ev.t_s, float(ev.ramp_s)
            self.log.append((ev.t_s, f"supply {ev.value:.1f} V" + (f" over {ev.ramp_s:g} s" if ev.ramp_s else "")))
            return req
        elif ev.kind == "reset":
            raise ValueError("a scheduled controller reset is not supported over ROS yet "
                             "(the reset service has no time); use it in closed-loop runs")
        return None

    def run(self, progress=None, wall_timeout_s: float = 120.0, tick=None) -> None:
        """Until the sim time reaches the duration; ``tick(self)`` after every spin may act
        on the run (kill a process) and returns True to end it early."""
        start = time.monotonic()
        next_progress = 0.0
        live = list(self.live)
        while self.t_s < self.duration_s:
            self.spin_once(0.01)
            self._send_live(live)
            if tick is not None and tick(self):
                return
            if progress and self.t_s >= next_progress:
                progress(self)
                next_progress += 0.25
            if time.monotonic() - start > wall_timeout_s:
                raise TimeoutError(f"scenario did not finish within {wall_timeout_s:.0f} s wall time "
                                   f"(sim time {self.t_s:.3f} s)")
        # /clock runs ahead of the truth samples: take those still queued
        deadline = time.monotonic() + 5.0
        while (not self.trace or self.trace[-1][0] < self.duration_s - 1e-9) and time.monotonic() < deadline:
            self.spin_once(0.01)
        for _ in range(20):            # last status updates
            self.spin_once(0.01)

    def _send_live(self, live: list) -> None:
        """The live events now due, and the vehicle's signals again at their cycle (wall time:
        the selector's staleness is)."""
        while live and live[0].t_s <= self.t_s + 1e-9:
            ev = live.pop(0)
            if ev.kind == "gear":
                if self._vehicle is not None:
                    # the signals fresh as the request is judged: a runner held up past the
                    # selector's vehicle_timeout (wall) would otherwise have it judge them missing
                    self.pub_vehicle.publish(self._vehicle)
                    self._vehicle_sent = time.monotonic()
                self.pub_req.publish(GearRequest(gear=ev.value, source="scenario"))
                self.log.append((ev.t_s, f"request {Gear(ev.value).name}"))
            else:
                v = ev.value
                self._vehicle = VehicleState(speed_kph=v.speed_kph, brake_pressed=v.brake, ignition_on=v.ignition,
                                             speed_valid="speed" not in v.invalid,
                                             brake_valid="brake" not in v.invalid,
                                             ignition_valid="ignition" not in v.invalid, source="scenario")
                self._vehicle_sent = 0.0
                self.log.append((ev.t_s, v.describe()))
        now = time.monotonic()
        if self._vehicle is not None and now - self._vehicle_sent >= self.vehicle_period_s:
            self.pub_vehicle.publish(self._vehicle)
            self._vehicle_sent = now

    def trace_array(self) -> dict[str, np.ndarray]:
        rows = sorted(set(self.trace))
        cols = list(zip(*rows)) if rows else [[] for _ in TRACE_FIELDS]
        return {k: np.asarray(v) for k, v in zip(TRACE_FIELDS, cols)}

    def unprovoked_faults(self) -> list[dict]:
        """The faults the controller latched before the scenario injected any (a plant fault or
        a supply change): a run that should have been clean was not. Every shipped scenario is
        clean on the closed-loop core up to its first injection."""
        # (after the run's end the stack is being stopped: a controller that outlives its plant
        # by 50 ms latches a measurement timeout there, as it must)
        first = min([e.t_s for e in self.events if e.kind in ("fault", "supply")] + [self.duration_s])
        origin = self.origin_s or 0.0
        out, seen = [], 0
        for t, _state, _gear, faults, msg in self.status_log:
            if t - origin >= first:
                break
            if faults & ~seen:
                out.append({"t_s": t - origin, "faults": fault_names(faults & ~seen), "message": msg})
            seen |= faults
        return out

    def phases(self) -> list[dict]:
        """Per-phase summary: the spans between scenario events."""
        tr = self.trace_array()
        bounds = [0.0] + [e.t_s for e in self.events] + [self.duration_s]
        names = ["boot + spring loading"] + [text for _, text in sorted(self.log)]
        rows = []
        # the selector answers this run's requests in their order, and its counters number its
        # decisions: the n-th of the run that is not its own (auto-P) answers the n-th request
        # (one lost on its way, a request not answered in time, is missing here: not another's)
        answers, own_before = {}, 0
        for d in sorted(self.decisions, key=lambda d: d[5]):
            if d[5] <= self._decided_base:
                continue                                  # (from before this run)
            if d[1] != "scenario":
                own_before += 1
            else:
                answers[d[5] - self._decided_base - own_before] = d[4]
        n_request = 0
        for k in range(len(bounds) - 1):
            a, b = bounds[k], bounds[k + 1]
            m = (tr["t"] > a) & (tr["t"] <= b + 1e-9) if len(tr["t"]) else np.array([], bool)
            origin = self.origin_s or 0.0
            faults = [s for s in self.status_log if s[0] - origin < b - 1e-6]
            last = faults[-1] if faults else None
            rows.append({
                "phase": names[k] if k < len(names) else f"phase {k}",
                "start_s": a, "duration_s": b - a,
                "peak_current_a": float(np.abs(tr["current"][m]).max()) if m.any() else float("nan"),
                "final_cable_m": float(tr["cable"][m][-1]) if m.any() else float("nan"),
                "state": State(last[1]).name if last else "?",
                "faults": fault_names(last[3]) if last else "?",
            })
            own = [d[4] for d in self.decisions if d[1] != "scenario" and a - 1e-6 <= d[0] < b]
            if k > 0 and names[k].startswith("request"):
                n_request += 1
                if n_request in answers:
                    rows[-1]["decision"] = answers[n_request]
                    if answers[n_request].startswith("scheduled:"):
                        # the selector judged the code only; the controller the state, at its time
                        taken = next((msg for t, *_, msg in self.status_log if a - 1e-6 <= t - origin < b
                                      and msg.startswith(("refused", "accepted", "shifting"))), None)
                        if taken:
                            rows[-1]["decision"] += f"; at its time the controller: {taken}"
            elif own:
                rows[-1]["decision"] = own[0]
        return rows
