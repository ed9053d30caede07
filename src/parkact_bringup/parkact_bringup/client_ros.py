"""What the ``parkact`` command asks of a running stack: a shift through the action, a fault
into the simulated plant. Each opens its own ROS session and returns a plain result."""
from __future__ import annotations

import time
from dataclasses import dataclass

from parkact_ros.node_main import ros_session


@dataclass
class ShiftOutcome:
    """``answer``: ``done`` (the result is in), ``rejected`` (``message`` says why, from the
    selector's decision topic), ``no server``, ``no answer`` (to the goal, or no result)."""

    answer: str
    success: bool = False
    message: str = ""
    gear: int = 255
    position_m: float = 0.0
    duration_s: float = 0.0


#: s: how long a shift waits for the decision topic's history before it sends its goal
HISTORY_WAIT_S = 0.5
#: s: a refused shift's reason is the newest refusal once no decision came for this long
ANSWER_QUIET_S = 0.15


def decision_number(decision) -> int:
    """The selector's number for ``decision``: how many it had made, this one included."""
    return decision.accepted_count + decision.refused_count


def shift(gear: int, timeout_s: float) -> ShiftOutcome:
    """Send a Shift goal and wait for its result."""
    import rclpy
    from parkact_msgs.action import Shift
    from parkact_msgs.msg import SelectorDecision
    from rclpy.action import ActionClient

    from parkact_ros.qos import DECISION_QOS
    with ros_session():
        node = rclpy.create_node("parkact_shift")
        try:
            decisions = []
            node.create_subscription(SelectorDecision, "/parkact/selector/decision", decisions.append, DECISION_QOS)
            client = ActionClient(node, Shift, "/parkact/shift")
            if not client.wait_for_server(timeout_sec=timeout_s):
                return ShiftOutcome("no server", message="no /parkact/shift action server (is the stack up? parkact up)")
            # the decision topic keeps its last 10 for a late joiner: what came before the goal is
            # not its answer (numbered by the selector's counters). They come as the reader
            # matches, by the time the action server is seen; a selector that has decided nothing
            # yet costs this wait once
            sub_ready = time.monotonic() + HISTORY_WAIT_S
            while not decisions and time.monotonic() < sub_ready and node.count_publishers("/parkact/selector/decision"):
                rclpy.spin_once(node, timeout_sec=0.05)
            before = max((decision_number(d) for d in decisions), default=-1)
            fut = client.send_goal_async(Shift.Goal(gear=int(gear)))
            rclpy.spin_until_future_complete(node, fut, timeout_sec=timeout_s)
            handle = fut.result()
            if handle is None:
                return ShiftOutcome("no answer", message=f"no answer to the shift goal within {timeout_s:g} s")
            if not handle.accepted:
                # the selector publishes why on its decision topic as it answers
                def answers():
                    return [d for d in decisions if d.source == "action" and not d.accepted and decision_number(d) > before]
                deadline = time.monotonic() + 2.0
                while not answers() and time.monotonic() < deadline:
                    rclpy.spin_once(node, timeout_sec=0.05)
                # the history may have come only now, just ahead of this goal's own refusal (one
                # writer delivers in order): the newest refusal once the topic has gone quiet
                quiet_until = time.monotonic() + ANSWER_QUIET_S
                while time.monotonic() < min(quiet_until, deadline):
                    n = len(decisions)
                    rclpy.spin_once(node, timeout_sec=0.02)
                    if len(decisions) > n:
                        quiet_until = time.monotonic() + ANSWER_QUIET_S
                own = answers()
                why = max(own, key=decision_number).reason if own else "no reason received"
                return ShiftOutcome("rejected", message=why)
            res_fut = handle.get_result_async()
            rclpy.spin_until_future_complete(node, res_fut, timeout_sec=timeout_s)
            if res_fut.result() is None:
                return ShiftOutcome("no answer", message="no result within the timeout")
            r = res_fut.result().result
            return ShiftOutcome("done", r.success, r.message, r.gear, r.position, r.duration)
        finally:
            node.destroy_node()


def inject_fault(fault: int, timeout_s: float) -> tuple[bool | None, str]:
    """``(success, message)`` of the plant's answer; ``(None, why)`` when there was none."""
    import rclpy
    from parkact_msgs.srv import InjectFault

    from parkact_ros.services import call_service
    with ros_session():
        node = rclpy.create_node("parkact_fault")
        try:
            cli = node.create_client(InjectFault, "/parkact/plant/inject_fault")
            if not cli.wait_for_service(timeout_sec=timeout_s):
                return None, "no /parkact/plant/inject_fault service (is a simulated plant up?)"
            resp = call_service(cli, InjectFault.Request(fault=int(fault)),
                                lambda t: rclpy.spin_once(node, timeout_sec=t), timeout_s)
            if resp is None:
                return None, "no answer from the plant"
            return resp.success, resp.message
        finally:
            node.destroy_node()
