"""``parkact fault KIND``: a fault into a running simulated plant."""
from __future__ import annotations

from .common import fail


def add_parsers(sub) -> None:
    p = sub.add_parser("fault", help="inject a fault into a running simulated plant")
    p.add_argument("kind", help="power_loss, power_restore, position_sensor_open, position_sensor_stuck, "
                                "current_sensor_open, cable_blocked, clear")
    p.add_argument("--timeout", type=float, default=5.0)
    p.set_defaults(func=cmd_fault)


def cmd_fault(args) -> int:
    from parkact_sim.scenario import FAULT_NAMES
    if args.kind not in FAULT_NAMES:
        return fail(f"unknown fault {args.kind!r}; known: {', '.join(FAULT_NAMES)}")
    import rclpy
    from parkact_msgs.srv import InjectFault

    from parkact_ros.services import call_service
    rclpy.init()
    node = rclpy.create_node("parkact_fault")
    cli = node.create_client(InjectFault, "/parkact/plant/inject_fault")
    try:
        if not cli.wait_for_service(timeout_sec=args.timeout):
            return fail("no /parkact/plant/inject_fault service (is a simulated plant up?)", 1)
        req = InjectFault.Request(fault=int(FAULT_NAMES[args.kind]))
        resp = call_service(cli, req, lambda t: rclpy.spin_once(node, timeout_sec=t), args.timeout)
        if resp is None:
            return fail("no answer from the plant", 1)
        print(resp.message)
        return 0 if resp.success else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
