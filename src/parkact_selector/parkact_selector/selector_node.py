"""ROS 2 node: the driver's P / not-P request, validated. ``ros2 run parkact_selector selector``.

Subscribes ``/parkact/gear_request`` (CLI, ``ros2 topic pub``, later CAN) and the controller's
``/parkact/status``; forwards accepted requests on ``/parkact/gear_command`` (keeping their
stamp: a future stamp schedules the request); refuses unknown codes and requests the state
forbids, with the reason in its log and diagnostics. Serves the ``/parkact/shift`` action.
"""
from __future__ import annotations

import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from parkact_msgs.action import Shift
from parkact_msgs.msg import ActuatorStatus, GearRequest
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node

from parkact_common.codes import Gear, State, check_requested_gear
from parkact_common.config import config_path
from parkact_common.params_io import ParameterError, load_params
from parkact_common.ros import (REQUEST_QOS, STATUS_QOS, declare_nested, diagnostics, read_nested, run_node,
                                stamp_to_s)

from .validation import validate

NODE_NAME = "selector"


class SelectorNode(Node):
    def __init__(self):
        super().__init__(NODE_NAME)
        declare_nested(self, load_params([config_path("selector.yaml")], NODE_NAME))
        raw = read_nested(self, [n for n in self._parameters if n != "use_sim_time"])
        self.shift_timeout_s = float(raw["shift_timeout_s"])
        if not self.shift_timeout_s > 0:
            raise ParameterError("parameter 'shift_timeout_s' must be > 0")
        self.status: ActuatorStatus | None = None
        # (target gear, stamp) of the controller's latest status entering SHIFTING: where a
        # shift's duration starts (the last status before a request can be a status period old)
        self.shift_started = None
        self.accepted = 0
        self.refused = 0
        self.last_decision = "none yet"
        group = ReentrantCallbackGroup()
        self.pub_cmd = self.create_publisher(GearRequest, "/parkact/gear_command", REQUEST_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(GearRequest, "/parkact/gear_request", self.on_request, REQUEST_QOS,
                                 callback_group=group)
        self.create_subscription(ActuatorStatus, "/parkact/status", self.on_status, STATUS_QOS,
                                 callback_group=group)
        self.create_timer(1.0, self.publish_diagnostics)
        self.action = ActionServer(self, Shift, "/parkact/shift", execute_callback=self.execute,
                                   goal_callback=lambda goal: GoalResponse.ACCEPT,
                                   cancel_callback=lambda handle: CancelResponse.ACCEPT,
                                   callback_group=group)

    def on_status(self, msg: ActuatorStatus):
        prev = self.status
        if msg.state == State.SHIFTING and (prev is None or prev.state != State.SHIFTING
                                            or prev.target_gear != msg.target_gear):
            self.shift_started = (msg.target_gear, msg.header.stamp)
        self.status = msg

    def decide(self, gear: int) -> tuple[bool, str]:
        st = self.status
        ok, why = validate(gear, State(st.state) if st else None, bool(st and st.spring_loaded))
        self.last_decision = why
        if ok:
            self.accepted += 1
            self.get_logger().info(why)
        else:
            self.refused += 1
            self.get_logger().warn(why)
        return ok, why

    def forward(self, gear: int, source: str, stamp=None):
        msg = GearRequest()
        if stamp is not None:
            msg.header.stamp = stamp
        msg.gear = gear
        msg.source = source
        self.pub_cmd.publish(msg)

    def on_request(self, msg: GearRequest):
        st = self.status
        now_s = stamp_to_s(st.header.stamp) if st is not None else 0.0
        if stamp_to_s(msg.header.stamp) > now_s + 1e-3:
            # scheduled for a later time: only the code can be judged now; the controller
            # judges the state when the request takes effect (and says why if it refuses)
            gear, why = check_requested_gear(msg.gear)
            if gear is None:
                self.refused += 1
                self.last_decision = why
                self.get_logger().warn(why)
                return
            self.accepted += 1
            self.last_decision = f"scheduled: {gear.name} at t={stamp_to_s(msg.header.stamp):.3f} s"
            self.get_logger().info(self.last_decision)
            self.forward(msg.gear, msg.source or "gear_request", msg.header.stamp)
            return
        ok, _ = self.decide(msg.gear)
        if ok:
            self.forward(msg.gear, msg.source or "gear_request", msg.header.stamp)

    async def execute(self, handle):
        gear = handle.request.gear
        result = Shift.Result()
        ok, why = self.decide(gear)
        if not ok:
            handle.abort()
            result.success, result.message = False, why
            return result
        t0 = time.monotonic()
        self.shift_started = None
        self.forward(gear, "action")
        feedback = Shift.Feedback()
        started = False
        while rclpy.ok():
            st = self.status
            if st is not None:
                feedback.position, feedback.state = st.position, st.state
                handle.publish_feedback(feedback)
                if st.target_gear == gear and st.state != State.READY:
                    started = True
                done = st.state == State.READY and st.gear == gear and st.target_gear == gear
                if done and (started or st.gear == gear):
                    result.success = True
                    result.message = f"in {Gear(gear).name}"
                    break
                if st.state in (State.FAULT, State.EMERGENCY) and (started or time.monotonic() - t0 > 0.2):
                    result.success = False
                    result.message = f"failed: {st.message}"
                    break
            if handle.is_cancel_requested:
                handle.canceled()
                result.message = "canceled"
                return result
            if time.monotonic() - t0 > self.shift_timeout_s:
                result.success = False
                result.message = f"failed: not in {Gear(gear).name} after {self.shift_timeout_s:.1f} s (wall)"
                break
            time.sleep(0.005)
        st = self.status
        result.gear = st.gear if st else Gear.UNKNOWN
        result.position = st.position if st else 0.0
        shift_start = self.shift_started
        if st is not None and shift_start is not None and shift_start[0] == gear:
            result.duration = stamp_to_s(st.header.stamp) - stamp_to_s(shift_start[1])
        (handle.succeed if result.success else handle.abort)()
        return result

    def publish_diagnostics(self):
        self.pub_diag.publish(diagnostics(
            self, "parkact/selector", DiagnosticStatus.OK if self.status is not None else DiagnosticStatus.WARN,
            self.last_decision, (("accepted", self.accepted), ("refused", self.refused))))


def main(args=None) -> int:
    # the action's execute callback waits on status updates: two threads
    return run_node(SelectorNode, "selector", args, executor_factory=lambda: MultiThreadedExecutor(num_threads=2))


if __name__ == "__main__":
    sys.exit(main())
