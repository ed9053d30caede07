"""One node of a name on a ROS domain, however it was started.

Two plants (or two controllers) on one domain take each other's samples, commands and service
calls. The launcher refuses to bring a stack up beside another (``parkact_bringup.stack``); a
managed node started by hand (``ros2 run``, ``node.autostart``) refuses to configure beside a
node of its own name, with this module.

A node whose process died without leaving the graph (SIGKILL, a crash) stays listed until its
DDS participant's lease runs out, and the graph alone cannot tell it from a live one (the two
even serve the same service names). So a namesake is first waited out for the lease: a node
restarted by hand after a crash comes up once the dead one's entry is gone; a live one is
still there at the end, and this node is refused.

Settings: ``config/ros_graph.yaml``.
"""
from __future__ import annotations

import os
import time
from typing import Callable

import yaml

from parkact_common.config import config_path


def graph_config() -> dict:
    """``config/ros_graph.yaml``: how long discovery takes here, how long a dead node stays listed."""
    return yaml.safe_load(config_path("ros_graph.yaml").read_text())


def namesakes(node) -> int:
    """How many other nodes the graph lists under ``node``'s own name and namespace."""
    me = (node.get_name(), node.get_namespace())
    return sum((name, ns) == me for name, ns in node.get_node_names_and_namespaces()) - 1


def refusal_beside_a_namesake(node, stop: Callable[[], bool] = lambda: False,
                              clock: Callable[[], float] = time.monotonic,
                              sleep: Callable[[float], None] = time.sleep, step: str = "configure") -> str | None:
    """Why ``node`` must not configure beside a namesake, or None.

    Looks at the graph for ``discovery_wait_s`` (a running stack's nodes are discovered within
    it); a namesake found is waited for up to ``dds_lease_s`` to leave (logged at once, as a
    warning). ``stop()`` true ends the wait with no refusal (the caller is stopping anyway).
    ``step``: what the node does once no namesake is left (``"configure"``, ``"start"``).
    """
    cfg = graph_config()
    discovery_s, lease_s, poll_s = (float(cfg[k]) for k in ("discovery_wait_s", "dds_lease_s", "poll_s"))
    name = node.get_fully_qualified_name()
    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    deadline = clock() + discovery_s
    while not namesakes(node):
        if stop() or clock() > deadline:
            return None
        sleep(poll_s)
    node.get_logger().warn(
        f"the graph of ROS_DOMAIN_ID={domain} lists another {name}: waiting up to {lease_s:.0f} s for it to "
        f"leave before it may {step} (a node killed without stopping stays listed until its DDS lease ends)")
    deadline = clock() + lease_s
    while namesakes(node):
        if stop():
            return None
        if clock() > deadline:
            return (f"another {name} runs on this ROS domain (ROS_DOMAIN_ID={domain}), still listed after "
                    f"{lease_s:.0f} s: two would take each other's samples, commands and service calls, so this "
                    f"one does not {step}. Stop the other one, or start this one on a domain of its own "
                    "(ROS_DOMAIN_ID=N ros2 run ...)")
        sleep(poll_s)
    node.get_logger().info(f"the other {name} has left the graph: going on to {step}")
    return None
