"""``parkact shift {P,notP}``: the Shift action against a running stack."""
from __future__ import annotations

import time

from .common import fail, gear_name


def add_parsers(sub) -> None:
    p = sub.add_parser("shift", help="ask a running stack to shift; print the result")
    p.add_argument("gear", help="P or notP")
    p.add_argument("--timeout", type=float, default=15.0)
    p.set_defaults(func=cmd_shift)


def cmd_shift(args) -> int:
    from parkact_common.codes import parse_gear
    try:
        gear = parse_gear(args.gear)
    except ValueError as exc:
        return fail(str(exc))
    import rclpy
    from parkact_msgs.action import Shift
    from parkact_msgs.msg import SelectorDecision
    from rclpy.action import ActionClient

    from parkact_ros.qos import DECISION_QOS
    rclpy.init()
    node = rclpy.create_node("parkact_shift")
    decisions = []
    node.create_subscription(SelectorDecision, "/parkact/selector/decision", decisions.append, DECISION_QOS)
    client = ActionClient(node, Shift, "/parkact/shift")
    try:
        if not client.wait_for_server(timeout_sec=args.timeout):
            return fail("no /parkact/shift action server (is the stack up? parkact up)", 1)
        fut = client.send_goal_async(Shift.Goal(gear=int(gear)))
        rclpy.spin_until_future_complete(node, fut, timeout_sec=args.timeout)
        handle = fut.result()
        if handle is None:
            return fail(f"no answer to the shift goal within {args.timeout:g} s", 1)
        if not handle.accepted:
            # the selector publishes why on its decision topic just before it answers
            deadline = time.monotonic() + 2.0
            while not any(d.source == "action" and not d.accepted for d in decisions) and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            why = next((d.reason for d in reversed(decisions) if d.source == "action" and not d.accepted),
                       "no reason received")
            return fail(f"shift goal rejected: {why}", 1)
        res_fut = handle.get_result_async()
        rclpy.spin_until_future_complete(node, res_fut, timeout_sec=args.timeout)
        if res_fut.result() is None:
            return fail("no result within the timeout", 1)
        r = res_fut.result().result
        print(f"{'ok' if r.success else 'FAILED'}: {r.message}; gear {gear_name(r.gear)}, "
              f"position {r.position * 1e3:.3f} mm, {r.duration:.3f} s")
        return 0 if r.success else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
