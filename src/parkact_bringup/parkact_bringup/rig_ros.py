"""ROS helpers of the rig's tools: what a running rig node reports on ``/parkact/rig/state``."""
from __future__ import annotations

import time


def average_pot_counts(seconds: float, timeout_s: float = 5.0) -> tuple[float, int]:
    """The mean raw pot counts over ``seconds`` of the rig's samples, and how many there were."""
    import rclpy
    from parkact_msgs.msg import RigState

    from parkact_ros.node_main import ros_session
    from parkact_ros.qos import TRUTH_QOS
    counts = []
    with ros_session():
        node = rclpy.create_node("parkact_rig_calibrate")
        try:
            node.create_subscription(RigState, "/parkact/rig/state",
                                     lambda m: counts.append(m.pot_counts) if m.link_up else None, TRUTH_QOS)
            deadline = time.monotonic() + timeout_s
            while not counts:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"no sample on /parkact/rig/state within {timeout_s:g} s: is the rig node "
                                       "running and its link up?")
                rclpy.spin_once(node, timeout_sec=0.05)
            counts.clear()
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.01)
        finally:
            node.destroy_node()
    if not counts:
        raise TimeoutError("the rig's samples stopped while averaging")
    return sum(counts) / len(counts), len(counts)
