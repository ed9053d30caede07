"""One node of a name on a ROS domain, however it was started.

Two plants (or two controllers) on one domain take each other's samples, commands and service
calls. The launcher refuses to bring a stack up beside another (``parkact_bringup.stack``); a
managed node started by hand (``ros2 run``, ``node.autostart``) refuses to configure beside a
node of its own name, with this module.

A node whose process died without leaving the graph (SIGKILL, a crash, or a clean stop whose
leaving datagram was lost) stays listed until its DDS participant's lease runs out, and the
graph alone cannot tell it from a live one (the two even serve the same service names). Its
endpoints' GUIDs can: a Fast DDS GUID prefix carries its host and process id
(:func:`participant_process`), and a participant made now discovers the live ones alone
(:func:`listed_afresh`), so a namesake whose process is gone is not counted. One that cannot be
told (another vendor, another host) is waited out for the lease: a node restarted by hand after
a crash comes up once the dead one's entry is gone; a live one is still there at the end, and
this node is refused.

Settings: ``config/ros_graph.yaml``.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Callable

import yaml

from parkact_common.config import config_path


def graph_config() -> dict:
    """``config/ros_graph.yaml``: how long discovery takes here, how long a dead node stays listed."""
    return yaml.safe_load(config_path("ros_graph.yaml").read_text())


#: the first two bytes of every GUID prefix Fast DDS makes (its vendor id)
FASTDDS_VENDOR = b"\x01\x0f"


def participant_process(gid: bytes) -> tuple[bytes, int] | None:
    """(host id, the process id's low 16 bits) of a Fast DDS endpoint or participant GUID, or
    None for another vendor's.

    Fast DDS 2.x builds a participant's GUID prefix as vendor (2 bytes), host id (2), process id
    (its low 2 bytes, little-endian), random (2), participant id (4) (``GuidUtils``); the graph
    entries of one participant share it. :func:`listed_in` checks the layout on this
    process's own GUID before it trusts it.
    """
    gid = bytes(gid)
    if len(gid) < 12 or gid[:2] != FASTDDS_VENDOR:
        return None
    return gid[2:4], int.from_bytes(gid[4:6], "little")


def _participants_of(node, name: str, namespace: str) -> set[bytes]:
    """The GUID prefixes of the participants the graph lists a node ``namespace/name`` in (by
    its publishers: every rclpy node has /rosout and /parameter_events)."""
    try:
        topics = [t for t, _ in node.get_publisher_names_and_types_by_node(name, namespace)]
    except Exception:  # noqa: BLE001 - rclpy raises NodeNameNonExistentError once it has left
        return set()
    return {bytes(info.endpoint_gid)[:12] for t in topics for info in node.get_publishers_info_by_topic(t)
            if info.node_name == name and info.node_namespace == namespace}


def _own_host(node) -> bytes | None:
    """The host id in ``node``'s own participant's GUID, or None when that GUID does not carry
    this process's id (another middleware or layout: nothing read from GUIDs is trusted)."""
    own = [p for g in _participants_of(node, node.get_name(), node.get_namespace())
           if (p := participant_process(g)) is not None and p[1] == os.getpid() & 0xFFFF]
    return own[0][0] if own else None


def _live_pids(proc: str) -> dict[int, list[int]]:
    """The low 16 bits of each live process id here -> those process ids."""
    live: dict[int, list[int]] = {}
    for e in os.scandir(proc):
        if e.name.isdigit():
            live.setdefault(int(e.name) & 0xFFFF, []).append(int(e.name))
    return live


@dataclass(frozen=True)
class Listed:
    """One participant the graph lists a node of some name in, and what its GUID tells of it."""

    guid_prefix: bytes
    #: "gone" (of this host, no live process has its id), "live" (of this host; ``pids`` are the
    #: live processes whose id it may be), "elsewhere" (another host), "unknown" (not a Fast DDS
    #: GUID, or this process's own GUID does not carry its id: nothing read from GUIDs is trusted)
    state: str
    pids: tuple[int, ...] = ()

    def __str__(self) -> str:
        if self.state == "live":
            return " or ".join(f"pid {pid} ({_cmdline(pid)})" for pid in self.pids)
        if self.state == "gone":
            return f"a process gone (pid ...{participant_process(self.guid_prefix)[1]:04x})"
        return f"participant {self.guid_prefix.hex()}" + (" of another host" if self.state == "elsewhere" else "")


def listed_in(node, name: str, namespace: str = "/", proc: str = "/proc") -> list[Listed]:
    """The participants the graph (as ``node`` sees it) lists a node ``namespace/name`` in.

    A node whose process is gone stays listed to a participant that saw it live until its lease
    ends: a stack stopped cleanly whose leaving was missed, and the next stack of a suite was
    refused as beside "another stack" (a suite beside a real-time stack, session 37).
    """
    host, live = _own_host(node), _live_pids(proc)
    found = []
    for g in sorted(_participants_of(node, name, namespace)):
        p = participant_process(g)
        if p is None or host is None:
            found.append(Listed(g, "unknown"))
        elif p[0] != host:
            found.append(Listed(g, "elsewhere"))
        elif p[1] not in live:
            found.append(Listed(g, "gone"))
        else:
            found.append(Listed(g, "live", tuple(live[p[1]])))
    return found


def listed_afresh(names, namespace: str = "/", wait_s: float | None = None) -> dict[str, int] | None:
    """How many nodes of each of ``names`` (in ``namespace``) a participant made now lists,
    the most seen over ``wait_s`` (``discovery_wait_s``), or None if it did not see each of them
    at least once (a look too short to judge by).

    A dead participant cannot be discovered anew, so this counts the nodes of live participants
    alone, in any process or container that shares this domain: an entry still listed to an
    older participant after its process ended (a leaving missed) is not among them. Nor is one
    whose GUID a lookup in this host's ``/proc`` would take for gone while it lives in another
    PID namespace (a container sharing the host's network).
    """
    import rclpy
    cfg = graph_config()
    wait_s = float(cfg["discovery_wait_s"]) if wait_s is None else wait_s
    names = list(names)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        look = rclpy.create_node("parkact_graph_look", context=context, enable_rosout=False,
                                 start_parameter_services=False)
        most, deadline = dict.fromkeys(names, 0), time.monotonic() + wait_s
        while time.monotonic() < deadline:
            listed = [n for n, ns in look.get_node_names_and_namespaces() if ns == namespace]
            for n in names:
                most[n] = max(most[n], listed.count(n))
            time.sleep(float(cfg["poll_s"]))
        look.destroy_node()
        return most if all(most.values()) else None
    finally:
        context.try_shutdown()


def describe(listed: list[Listed]) -> str:
    """Which processes these entries (:func:`listed_in`) are in, as far as their GUIDs tell, for
    a refusal's message ("pid 4242 (python3 ...)", "a process gone", "another host")."""
    return "; ".join(str(x) for x in listed) or "no endpoints listed"


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode(errors="replace").strip()[:120]
    except OSError:
        return "gone meanwhile"


def namesakes(node) -> int:
    """How many other live nodes the graph lists under ``node``'s own name and namespace (one
    of a process gone is not counted: :func:`listed_in`, :func:`listed_afresh`)."""
    me = (node.get_name(), node.get_namespace())
    listed = sum((name, ns) == me for name, ns in node.get_node_names_and_namespaces()) - 1
    if listed <= 0 or not any(x.state == "gone" for x in listed_in(node, *me)):
        return max(0, listed)
    # (gone by its GUID: confirmed by a participant made now, which lists this node too)
    afresh = listed_afresh([me[0]], me[1])
    return listed if afresh is None else max(0, min(listed, afresh[me[0]] - 1))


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
            where = describe(listed_in(node, node.get_name(), node.get_namespace()))
            return (f"another {name} runs on this ROS domain (ROS_DOMAIN_ID={domain}), still listed after "
                    f"{lease_s:.0f} s (in {where}): two would take each other's samples, commands and service "
                    f"calls, so this one does not {step}. Stop the other one, or start this one on a domain of its own "
                    "(ROS_DOMAIN_ID=N ros2 run ...)")
        sleep(poll_s)
    node.get_logger().info(f"the other {name} has left the graph: going on to {step}")
    return None
