"""Processes that come and go beside a running stack, as the ``ros2`` command-line tools do.

Each ``ros2 topic echo``, ``ros2 service call`` or ``ros2 param get`` is a new rclpy process: it
joins the DDS graph (discovery traffic to every participant), does one thing and leaves. Those
are what faulted a real-time stack on a busy machine (issue 13), so the interactive soak keeps
them coming: ``python -m parkact_bringup.churn --every 1.0`` starts one per period, in turn
``list``, ``echo``, ``call``, ``param``; ``--once KIND`` is one such process.
"""
from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import time

from parkact_common.parent import child_env
from parkact_ros.node_main import upstream_tool_env

KINDS = ("list", "echo", "call", "param")


def once(kind: str, timeout_s: float = 5.0) -> int:
    """One CLI-like visit to the graph; 0 when it got its answer."""
    import rclpy
    from rclpy.node import Node
    rclpy.init()
    node = Node(f"churn_{kind}")
    ok = False
    try:
        deadline = time.monotonic() + timeout_s
        if kind == "list":                     # ros2 node list / topic list
            while time.monotonic() < deadline and not ok:
                rclpy.spin_once(node, timeout_sec=0.1)
                ok = "controller" in node.get_node_names() and bool(node.get_topic_names_and_types())
        elif kind == "echo":                   # ros2 topic echo /parkact/status --once
            from parkact_msgs.msg import ActuatorStatus
            from parkact_ros.qos import STATUS_QOS
            got = []
            node.create_subscription(ActuatorStatus, "/parkact/status", got.append, STATUS_QOS)
            while time.monotonic() < deadline and not got:
                rclpy.spin_once(node, timeout_sec=0.1)
            ok = bool(got)
        elif kind == "call":                   # ros2 service call /plant/get_state
            from lifecycle_msgs.srv import GetState
            from parkact_ros.services import call_service
            cli = node.create_client(GetState, "/plant/get_state")
            ok = call_service(cli, GetState.Request(), lambda t: rclpy.spin_once(node, timeout_sec=t),
                              timeout_s) is not None
        elif kind == "param":                  # ros2 param get /controller control_period_s
            from rcl_interfaces.srv import GetParameters
            from parkact_ros.services import call_service
            cli = node.create_client(GetParameters, "/controller/get_parameters")
            ok = call_service(cli, GetParameters.Request(names=["control_period_s"]),
                              lambda t: rclpy.spin_once(node, timeout_sec=t), timeout_s) is not None
        else:
            raise ValueError(f"unknown kind {kind!r}; known: {', '.join(KINDS)}")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0 if ok else 1


def churn(every_s: float, max_running: int = 2, visit_timeout_s: float = 20.0) -> dict:
    """Start a visitor every ``every_s`` until SIGTERM/SIGINT; returns how they ended.

    As a user at a terminal (or two) runs them: at most ``max_running`` at once; on a machine
    too busy to finish one in a period the next waits (``waited``) rather than piling up, and a
    visitor still there after ``visit_timeout_s`` is killed and counted ``failed``."""
    stop = {"now": False}

    def on_signal(signum, frame):
        stop["now"] = True
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, on_signal)
    running: list[tuple[str, subprocess.Popen, float]] = []
    counts = {"started": 0, "ok": 0, "failed": 0, "waited": 0}
    k = 0
    next_s = time.monotonic()
    def reap():
        for item in list(running):
            code = item[1].poll()
            if code is None and time.monotonic() - item[2] > visit_timeout_s:
                item[1].kill()
                code = item[1].wait(10)
            if code is not None:
                running.remove(item)
                counts["ok" if code == 0 else "failed"] += 1
    while not stop["now"]:
        if len(running) >= max_running:
            counts["waited"] += 1
            while not stop["now"] and len(running) >= max_running:
                time.sleep(0.05)
                reap()
            next_s = time.monotonic()
            continue
        kind = KINDS[k % len(KINDS)]
        # with Fast DDS's default transports, as the upstream ros2 tools come (the parkact
        # processes, whose environment this inherits, run UDP alone: parkact_ros.node_main)
        running.append((kind, subprocess.Popen([sys.executable, "-m", "parkact_bringup.churn", "--once", kind],
                                               env=child_env(**upstream_tool_env())),
                        time.monotonic()))
        counts["started"] += 1
        k += 1
        next_s += every_s
        while not stop["now"] and time.monotonic() < next_s:
            time.sleep(0.05)
            reap()
    for _, p, _ in running:
        p.kill()                               # a visitor is nothing to wait for
        p.wait(10)
    counts["killed_at_end"] = len(running)
    return counts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m parkact_bringup.churn", description=__doc__.split("\n\n")[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--once", choices=KINDS)
    g.add_argument("--every", type=float, metavar="S")
    args = ap.parse_args(argv)
    from parkact_common.parent import die_with_parent
    die_with_parent()                         # started by a command: ends with it
    if args.once:
        return once(args.once)
    import json
    print(json.dumps(churn(args.every)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
