"""ROS 2 node: the driver's gear request, validated. ``ros2 run parkact_selector selector``.

Subscribes ``/parkact/gear_request`` (CLI, ``ros2 topic pub``, later CAN) and the controller's
``/parkact/status``; forwards accepted requests on ``/parkact/gear_command`` (keeping their
stamp: a future stamp schedules the request). Every decision, with its reason, goes out on
``/parkact/selector/decision`` (``SelectorDecision``, transient local: a client that joins
late still sees the last one), in the log and in the diagnostics.

The ``/parkact/shift`` action: a goal is judged in the goal callback and rejected at once when
refused (the reason on the decision topic). One goal at a time, the newest wins: a goal
accepted while another runs aborts that one ("preempted"), as the driver's latest request is
the one the actuator carries out. Feedback and the result follow the controller's status
messages (:class:`parkact_selector.shift_goal.ShiftGoal`); the goal's own timeout
(``shift_timeout_s``, wall clock: lockstep runs faster than real time) aborts it.
"""
from __future__ import annotations

import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from parkact_msgs.action import Shift
from parkact_msgs.msg import ActuatorStatus, GearRequest, SelectorDecision, VehicleState
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.task import Future

from parkact_common.codes import Gear, State, check_requested_gear
from parkact_common.config import config_path
from parkact_common.params_io import ParameterError, Reader
from parkact_ros.diagnostics import OK, WARN, diagnostics
from parkact_ros.hot_path import arrival_s, take_queued
from parkact_ros.node_main import run_node
from parkact_ros.parameters import TypedParameters
from parkact_ros.qos import DECISION_QOS, DIAGNOSTICS_QOS, REQUEST_QOS, STATUS_FOLLOW_QOS, STATUS_QOS, stamp_to_s

from dataclasses import dataclass

from . import interlocks as il
from .shift_goal import Outcome, ShiftGoal
from .validation import validate

NODE_NAME = "selector"


@dataclass(frozen=True)
class SelectorParams:
    shift_timeout_s: float
    gears: tuple
    interlocks: il.InterlockParams
    check_namesakes: bool


def _parse(raw) -> SelectorParams:
    r = Reader(raw)
    return SelectorParams(r.number("shift_timeout_s", 0.01, 3600.0), r.gears("gears"), il.parse_interlocks(r.sub("interlocks")),
                          r.boolean("check_namesakes"))


class SelectorNode(Node):
    def __init__(self):
        super().__init__(NODE_NAME)
        self.parameters = TypedParameters(self, NODE_NAME, [config_path("selector.yaml")], _parse,
                                          ("shift_timeout_s", "interlocks."), self._retune)
        typed = self.parameters.typed()
        self.shift_timeout_s, self.interlocks, self.gears = typed.shift_timeout_s, typed.interlocks, typed.gears
        self.vehicle: il.Vehicle | None = None
        self.vehicle_heard = False
        self.deferred = None            # a P request held for the speed to drop: (gear, source, since)
        self.status: ActuatorStatus | None = None
        self.accepted = self.refused = 0
        self.last_decision = "none yet"
        # the goal under way: (handle, ShiftGoal, its result future, wall time accepted)
        self.goal = None
        self.pub_cmd = self.create_publisher(GearRequest, "/parkact/gear_command", REQUEST_QOS)
        self.pub_decision = self.create_publisher(SelectorDecision, "/parkact/selector/decision", DECISION_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        # the executor takes ready subscriptions in the order they were made: the vehicle's signals
        # and the status first, so a request that waited beside them (a loaded machine) is judged
        # on the newest, not on ones its wait made stale
        self.sub_vehicle = self.create_subscription(VehicleState, "/parkact/vehicle", self.on_vehicle, REQUEST_QOS)
        self.create_subscription(ActuatorStatus, "/parkact/status", self.on_status, STATUS_QOS)
        # the Shift goal follows every state change through a reader of its own, 5 s deep (at depth 10
        # a starved selector lost a whole shift's statuses); requests are judged on the one above,
        # whose short queue a starved selector has worked through sooner
        self.create_subscription(ActuatorStatus, "/parkact/status", self.on_goal_status, STATUS_FOLLOW_QOS)
        self.create_subscription(GearRequest, "/parkact/gear_request", self.on_request, REQUEST_QOS)
        steady = rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME)
        self.create_timer(1.0, self.publish_diagnostics, clock=steady)
        # these two run only while there is a goal or a held request: each timer's wake-up is a
        # round of rclpy's executor, and at 10 and 50 Hz they were most of an idle selector's
        # 7 % of a core (its status readers at 20 Hz are the rest)
        self.goal_timer = self.create_timer(0.1, self.check_goal, clock=steady, autostart=False)
        self.deferred_timer = self.create_timer(0.02, self.check_deferred, clock=steady, autostart=False)
        self.action = ActionServer(self, Shift, "/parkact/shift", execute_callback=self.execute,
                                   goal_callback=self.on_goal, handle_accepted_callback=self.on_accepted,
                                   cancel_callback=lambda handle: CancelResponse.ACCEPT)
        self.get_logger().info(f"serving /parkact/shift: gears {', '.join(Gear(g).name for g in self.gears)}")

    def _retune(self, typed, names):
        self.shift_timeout_s, self.interlocks = typed.shift_timeout_s, typed.interlocks

    # ------------------------------------------------------------------ decisions
    def decide(self, gear: int, source: str, ok: bool, why: str) -> bool:
        self.last_decision = why
        if ok:
            self.accepted += 1
            self.get_logger().info(f"{source}: {why}")
        else:
            self.refused += 1
            self.get_logger().warn(f"{source}: {why}")
        msg = SelectorDecision(gear=max(0, min(255, int(gear))), source=source, accepted=ok, reason=why,
                               accepted_count=self.accepted, refused_count=self.refused)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_decision.publish(msg)
        return ok

    def judge(self, gear: int) -> tuple[bool, str]:
        verdict, why = self.judge_with_vehicle(gear)
        return verdict == il.ACCEPT, why

    def judge_with_vehicle(self, gear: int, at_s: float | None = None) -> tuple[str, str]:
        """The actuator's state first (validate), then the vehicle's interlocks, their signals'
        freshness judged at ``at_s`` (``time.monotonic()``; default now)."""
        st = self.status
        ok, why = validate(gear, State(st.state) if st else None, bool(st and st.spring_loaded), self.gears)
        if not ok:
            return il.REFUSE, why
        current = Gear(st.gear) if st.gear in Gear._value2member_map_ else Gear.UNKNOWN
        verdict, reason = il.check(Gear(int(gear)), current, self.vehicle, self.vehicle_heard,
                                   time.monotonic() if at_s is None else at_s, self.interlocks)
        if verdict == il.ACCEPT:
            return verdict, why
        return verdict, ("held: " if verdict == il.DEFER else "refused: ") + reason

    def on_vehicle(self, msg: VehicleState, info: dict):
        # its age counted from its arrival, not from when a busy selector took it
        v = il.Vehicle(msg.speed_kph, msg.brake_pressed, msg.ignition_on, msg.speed_valid, msg.brake_valid,
                       msg.ignition_valid, arrival_s(info))
        before, self.vehicle, self.vehicle_heard = self.vehicle, v, True
        if self.interlocks.auto_p_on_ignition_off and il.ignition_went_off(before, v):
            # judged on the signal that turned it off, as it was when it came: a selector
            # descheduled for 0.11 s (a suite beside a real-time stack) refused its own P, the
            # speed in that very signal "0.11 s old"
            self.request(int(Gear.P), "auto_p (ignition off)", at_s=v.received_s)

    def request(self, gear: int, source: str, stamp=None, at_s: float | None = None):
        """A request to judge now, the vehicle's signals as they were at ``at_s`` (its arrival;
        default now): forwarded, refused, or held (P above the speed, p_defer)."""
        verdict, why = self.judge_with_vehicle(gear, at_s)
        if verdict == il.DEFER:
            self.deferred = (gear, source, time.monotonic())
            self.deferred_timer.reset()
            self.decide(gear, source, False, why)
            return
        self.deferred = None
        if self.decide(gear, source, verdict == il.ACCEPT, why):
            self.forward(gear, source, stamp)

    def check_deferred(self):
        # the signals the executor has yet to hand over first (as for a request): a held P
        # judged on older ones sees a vehicle gone silent
        take_queued(self.sub_vehicle, self.on_vehicle)
        if self.deferred is None:
            self.deferred_timer.cancel()
            return
        gear, source, since = self.deferred
        verdict, why = self.judge_with_vehicle(gear)
        if verdict == il.ACCEPT:
            self.deferred = None
            if self.decide(gear, source, True, f"{why} (held {time.monotonic() - since:.2f} s for the speed)"):
                self.forward(gear, source)
        elif verdict == il.REFUSE or time.monotonic() - since > self.interlocks.p_defer_timeout_s:
            self.deferred = None
            self.decide(gear, source, False, why if verdict == il.REFUSE else
                        f"refused: held {self.interlocks.p_defer_timeout_s:g} s and the speed did not drop")

    def forward(self, gear: int, source: str, stamp=None):
        msg = GearRequest(gear=gear, source=source)
        if stamp is not None:
            msg.header.stamp = stamp
        self.pub_cmd.publish(msg)

    def on_request(self, msg: GearRequest, info: dict):
        source = msg.source or "gear_request"
        # judged on every vehicle signal that came, at the request's arrival: a selector
        # descheduled for 0.11 s (a suite beside a real-time stack) refused leaving P as if the
        # vehicle had gone silent, the signals waiting in its queue
        arrived_s = arrival_s(info)
        take_queued(self.sub_vehicle, self.on_vehicle)
        st = self.status
        now_s = stamp_to_s(st.header.stamp) if st is not None else 0.0
        if stamp_to_s(msg.header.stamp) > now_s + 1e-3:
            # scheduled for a later time: only the code can be judged now; the controller
            # judges the state when the request takes effect (and says why if it refuses)
            gear, why = check_requested_gear(msg.gear, self.gears)
            ok = gear is not None
            why = why if not ok else f"scheduled: {gear.name} at t={stamp_to_s(msg.header.stamp):.3f} s"
            if ok and (self.vehicle_heard or self.interlocks.require_vehicle):
                # the interlocks judge the vehicle now; a request for later would pass them unseen
                ok, why = False, "refused: a request for a later time bypasses the vehicle interlocks (send it unstamped)"
        else:
            self.request(msg.gear, source, msg.header.stamp, at_s=arrived_s)
            return
        if self.decide(msg.gear, source, ok, why):
            self.forward(msg.gear, source, msg.header.stamp)

    def on_status(self, msg: ActuatorStatus):
        self.status = msg

    def on_goal_status(self, msg: ActuatorStatus):
        if self.goal is None:
            return
        handle, tracker, done, _ = self.goal
        handle.publish_feedback(Shift.Feedback(position=msg.position, state=msg.state))
        outcome = tracker.on_status(msg.state, msg.gear, msg.target_gear, msg.position, msg.message,
                                    stamp_to_s(msg.header.stamp), stamp_to_s(msg.state_since))
        if outcome is not None:
            self._finish(outcome)

    # ------------------------------------------------------------------ the action
    def on_goal(self, goal) -> GoalResponse:
        # (a goal is not held: P above the speed is refused here, p_defer holds topic requests)
        take_queued(self.sub_vehicle, self.on_vehicle)
        ok, why = self.judge(goal.gear)
        self.decide(goal.gear, "action", ok, why.replace("held: ", "refused: ") if not ok else why)
        return GoalResponse.ACCEPT if ok else GoalResponse.REJECT

    def on_accepted(self, handle):
        if self.goal is not None:
            self._finish(self._outcome(False, f"preempted by a new goal ({Gear(handle.request.gear).name})"))
        handle.execute()

    async def execute(self, handle):
        gear = Gear(handle.request.gear)
        st = self.status
        already = st is not None and st.state == State.READY and st.gear == gear and st.target_gear == gear
        done = Future()
        self.goal = (handle, ShiftGoal(gear, already, stamp_to_s(st.header.stamp) if st is not None else None),
                     done, time.monotonic())
        self.goal_timer.reset()
        self.forward(int(gear), "action")
        if already:
            self._finish(self._outcome(True, f"in {gear.name}"))
        outcome: Outcome = await done
        result = Shift.Result(success=outcome.success, gear=outcome.gear, position=outcome.position_m,
                              duration=outcome.duration_s, message=outcome.message)
        if outcome.message == "canceled":
            handle.canceled()
        elif outcome.success:
            handle.succeed()
        else:
            handle.abort()
        return result

    def _outcome(self, success: bool, message: str) -> Outcome:
        st = self.status
        return Outcome(success, message, st.gear if st else Gear.UNKNOWN, st.position if st else 0.0, 0.0)

    def _finish(self, outcome: Outcome):
        if self.goal is None:
            return
        done = self.goal[2]
        self.goal = None
        if not done.done():
            done.set_result(outcome)

    def check_goal(self):
        """The goal's cancel request and its timeout (no status may come: a stopped controller)."""
        if self.goal is None:
            self.goal_timer.cancel()
            return
        handle, _, _, since = self.goal
        if handle.is_cancel_requested:
            self._finish(self._outcome(False, "canceled"))
        elif time.monotonic() - since > self.shift_timeout_s:
            self._finish(self._outcome(False, f"failed: not in {Gear(handle.request.gear).name} after "
                                              f"{self.shift_timeout_s:.1f} s (wall)"))

    def close(self):
        """A goal still running ends aborted; the server goes before the node."""
        self._finish(self._outcome(False, "the selector is shutting down"))
        self.action.destroy()

    def publish_diagnostics(self):
        # the vehicle as the interlocks would judge a request now: fresh and valid, or unknown
        now, p = time.monotonic(), self.interlocks
        speed, v = il.speed_known(self.vehicle, now, p), il.fresh(self.vehicle, now, p)
        self.pub_diag.publish(diagnostics(
            self, "parkact/selector", OK if self.status is not None else WARN,
            self.last_decision, (("accepted", self.accepted), ("refused", self.refused),
                                 ("goal_active", self.goal is not None),
                                 ("vehicle", "heard" if self.vehicle_heard else "never"),
                                 ("vehicle_speed_kph", "unknown" if speed is None else f"{speed:.1f}"),
                                 ("brake_pressed", v.brake_pressed if v is not None and v.brake_valid else "unknown"))))


def main(args=None) -> int:
    return run_node(SelectorNode, "selector", args, setup_errors=(ParameterError,), namesake_check=NODE_NAME)


if __name__ == "__main__":
    sys.exit(main())
