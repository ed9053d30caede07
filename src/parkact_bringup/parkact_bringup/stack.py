"""Start the three nodes as separate processes (their ament executables) and stop them cleanly."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import yaml

from parkact_common.config import config_path
from parkact_common.params_io import deep_merge
from parkact_common.parent import child_env

NODES = (("parkact_plant", "plant", "plant.yaml"),
         ("parkact_controller", "controller", "controller.yaml"),
         ("parkact_selector", "selector", "selector.yaml"))
#: the managed (lifecycle) nodes, in the order they are configured and activated
MANAGED = ("controller", "plant")

#: node name -> when a node process of this process's stacks ended without leaving the graph
#: (killed, crashed): DDS lists it until its participant's lease runs out (``config/ros_graph.yaml``)
_UNCLEAN_ENDS: dict[str, list[float]] = {}


class AnotherStackError(RuntimeError):
    """Another stack's nodes are on this ROS domain: this one is not brought up beside them."""


def executable(package: str, name: str) -> Path:
    """``<prefix>/lib/<package>/<name>``, found through the ament index (as ``ros2 run`` does)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise FileNotFoundError(f"package {package} is not installed (run tools/setup.sh)") from None
    exe = Path(prefix) / "lib" / package / name
    if not exe.is_file():
        raise FileNotFoundError(f"{exe} is missing (run tools/setup.sh)")
    return exe


class serve_foxglove:
    """``with serve_foxglove(port):`` the Foxglove bridge as a process of its own for the block
    (beside a replay; a Stack starts its own); None: nothing."""

    def __init__(self, port: int | None):
        self.port, self.proc = port, None

    def __enter__(self):
        if self.port is not None:
            self.proc = subprocess.Popen([str(executable("parkact_bag", "foxglove_bridge")), "--ros-args", "-p",
                                          f"port:={int(self.port)}"], start_new_session=True,
                                         env=child_env())
        return self

    def __exit__(self, *exc):
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()


def _dump_threads(proc: subprocess.Popen, settle_s: float = 0.3) -> None:
    """Ask a node that outlived its grace time where its threads are (its log gets the
    tracebacks: :data:`parkact_ros.node_main.DUMP_SIGNAL`), before the SIGKILL that follows."""
    from parkact_ros.node_main import DUMP_SIGNAL
    try:
        os.kill(proc.pid, DUMP_SIGNAL)
        proc.wait(settle_s)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        pass


def write_overrides(node: str, params: dict, directory: Path) -> Path:
    path = directory / f"{node}-overrides.yaml"
    path.write_text(yaml.safe_dump({node: {"ros__parameters": params}}))
    return path


class Stack:
    """The plant, controller and selector processes.

    ``overrides`` maps a node name to nested parameter overrides; ``timing`` is the plant's
    ``lockstep`` or ``realtime``; ``real_time_factor`` paces lockstep (0: unpaced; None: as
    the parameter files say, 1.0 as shipped).
    """

    def __init__(self, timing: str = "lockstep", overrides: dict | None = None, extra_params: dict | None = None,
                 log_dir: Path | None = None, record: Path | None = None,
                 placement: dict | None = None, record_topics=(), real_time_factor: float | None = None,
                 rig_port: str | None = None, foxglove_port: int | None = None):
        """``placement`` maps a process name to ``(command prefix, extra environment)``: where it
        runs (e.g. ``nsenter`` into another host's namespaces, see ``netns``). ``rig_port``: the
        plant is the real one, the ``rig`` node on that serial port (its process is still
        called ``plant`` here; its node is ``rig``)."""
        self.rig_port = rig_port
        self.foxglove_port = foxglove_port        # the Foxglove bridge beside the nodes, on this port
        self.placement = placement or {}
        self.record_topics = list(record_topics)
        self.timing = timing
        self.real_time_factor = real_time_factor
        self.overrides = overrides or {}
        self.extra_params = extra_params or {}
        self.procs: dict[str, subprocess.Popen] = {}
        self._tmp = tempfile.TemporaryDirectory(prefix="parkact-")
        self.log_dir = Path(log_dir) if log_dir else Path(self._tmp.name)
        self.record = Path(record) if record else None

    def node_name(self, process: str) -> str:
        return "rig" if process == "plant" and self.rig_port else process

    def command(self, package: str, name: str, file: str) -> list[str]:
        if name == "plant" and self.rig_port:
            return self._rig_command()
        cmd = [str(executable(package, name)), "--ros-args", "--params-file", str(config_path(file))]
        for extra in self.extra_params.get(name, []):
            cmd += ["--params-file", str(extra)]
        over = dict(self.overrides.get(name, {}))
        if name in MANAGED:
            # the launcher drives the managed nodes' transitions (bring_up); the plant's timing is
            # the stack's. The controller learns it from the measurements' stamps, as it does
            # when started by hand
            node = dict(over.get("node", {}))
            node["autostart"] = False
            if name == "plant":
                node.setdefault("timing", self.timing)
                if self.real_time_factor is not None:
                    node.setdefault("real_time_factor", float(self.real_time_factor))
            over["node"] = node
        elif name == "selector":
            over["check_namesakes"] = False       # the domain was checked before anything started
        if over:
            cmd += ["--params-file", str(write_overrides(name, over, Path(self._tmp.name)))]
        return cmd

    def _rig_command(self) -> list[str]:
        over = deep_merge(self.overrides.get("rig", {}), {"port": str(self.rig_port), "autostart": False})
        cmd = [str(executable("parkact_plant", "rig")), "--ros-args", "--params-file", str(config_path("rig.yaml"))]
        for extra in self.extra_params.get("rig", []):
            cmd += ["--params-file", str(extra)]
        return cmd + ["--params-file", str(write_overrides("rig", over, Path(self._tmp.name)))]

    def start(self, names=None):
        if self.record is not None:
            cmd = [str(executable("parkact_bag", "recorder")), "--ros-args", "-p", f"output:={self.record}"]
            if self.record_topics:
                cmd += ["-p", "topics:=[" + ",".join(self.record_topics) + "]"]
            self.start_process("recorder", cmd)
        for package, name, file in NODES:
            if names and name not in names:
                continue
            self.start_process(name, self.command(package, name, file))
        if self.foxglove_port is not None:
            self.start_process("foxglove", [str(executable("parkact_bag", "foxglove_bridge")), "--ros-args",
                                            "-p", f"port:={int(self.foxglove_port)}"])
        return self

    def start_process(self, name, cmd):
        log = open(self.log_dir / f"{name}.log", "w")
        prefix, host_env = self.placement.get(name, ([], {}))
        # logs line by line: a node's log file is read while it runs, and after a crash
        # PARKACT_PARENT_PID: the node dies with this process, even one killed with SIGKILL
        env = child_env(RCUTILS_LOGGING_BUFFERED_STREAM="0", PYTHONUNBUFFERED="1", **host_env)
        self.procs[name] = subprocess.Popen([*prefix, *cmd], stdout=log, stderr=subprocess.STDOUT,
                                            start_new_session=True, env=env)

    def bring_up(self, node, spin_once, activate_plant: bool = True, timeout_s: float = 60.0) -> None:
        """Configure the managed nodes this stack runs, activate the controller and, unless told
        otherwise, the plant (a scenario runner activates it once every event is handed over:
        the lockstep clock then starts). ``node`` makes the service calls, ``spin_once(t)`` spins
        it. A failed transition raises ``LifecycleError`` with the node's log tail."""
        from .lifecycle import LifecycleClient, LifecycleError
        deadline = time.monotonic() + timeout_s
        managed = {n: LifecycleClient(node, self.node_name(n), spin_once) for n in MANAGED if n in self.procs}
        try:
            for name, m in managed.items():
                # its own node, not only the services: another stack's node of the same name
                # would make them ready, and a configure sent then reaches that one alone
                self.wait_started(name, deadline, spin_once)
                m.wait(deadline)
            # nothing is configured yet: a stack beside another one stops here
            self.refuse_a_second_stack(node, spin_once)
            for m in managed.values():
                self.check_alive()
                try:
                    m.configure(max(1.0, deadline - time.monotonic()))
                except LifecycleError:
                    # another stack's node of the same name may have answered (an active node
                    # refuses to configure): say so, if the graph shows it
                    self.refuse_a_second_stack(node, spin_once, seen=2)
                    raise
            # nor activated: the graph has had longer to list them all
            self.refuse_a_second_stack(node, spin_once)
            if "controller" in managed:
                managed["controller"].activate()
            if activate_plant and "plant" in managed:
                managed["plant"].activate()
        except LifecycleError as exc:
            tail = {n: self.logs().get(n, "")[-600:] for n in managed}
            raise LifecycleError(f"{exc}\n" + "\n".join(f"--- {n} log ---\n{t}" for n, t in tail.items())) from None
        self.managed = managed

    def refuse_a_second_stack(self, node, spin_once, seen: int = 1) -> None:
        """Raise :class:`AnotherStackError` if the graph (as ``node`` sees it) lists more nodes
        of a name this stack started than this stack's own: another stack (``parkact up``, a
        ``ros2 run``) runs on the same ROS domain, and the two would take each other's samples,
        commands and service calls. Waits up to ``discovery_wait_s`` for each name to be
        listed ``seen`` times; a node this process's stacks killed within the DDS lease
        (``dds_lease_s``) may still be listed and is not counted (``config/ros_graph.yaml``), nor
        one in a process this stack started (:func:`parkact_ros.namesakes.listed_in`), nor one a
        participant made now does not list (:func:`parkact_ros.namesakes.listed_afresh`).
        Another namesake listed is waited for up to that lease (said on stderr at once) before
        the refusal: a node stopped cleanly whose leaving was missed stays listed that long."""
        from parkact_ros.namesakes import describe, graph_config, listed_afresh, listed_in
        cfg = graph_config()
        lease_s = float(cfg["dds_lease_s"])
        names = [self.node_name(n) for _, n, _ in NODES if n in self.procs]
        deadline = time.monotonic() + float(cfg["discovery_wait_s"])
        ours = {p.pid for p in self.procs.values()}
        foreign_since, said_excused, afresh = None, False, None
        while True:
            counts = Counter(n for n, ns in node.get_node_names_and_namespaces() if ns == "/")
            now = time.monotonic()
            ghosts = {n: sum(now - t < lease_s for t in _UNCLEAN_ENDS.get(n, ())) for n in names}
            # an extra namesake is another stack's unless its GUID puts it in a process this
            # stack started (one of its own listed twice), or a participant made now, which
            # discovers the live alone, lists no more than this stack's own: twice a suite beside
            # a real-time stack had a stack refused for "2 nodes named /selector" with no other
            # stack running (session 37; the extra one with no endpoints listed)
            extra = [n for n in names if counts[n] - 1 > ghosts[n]]
            told = {n: listed_in(node, n) for n in extra}
            own = [n for n, x in told.items() if x and all(e.state == "live" and set(e.pids) & ours for e in x)]
            unsure = [n for n in extra if n not in own]
            if unsure and afresh is None:
                # once per check (it takes discovery_wait_s), again if it did not yet see this stack's own
                afresh = listed_afresh(names)
            foreign = [n for n in unsure if (afresh or {}).get(n, 2) > 1]
            if extra and not foreign and not said_excused:
                said_excused = True
                print("the graph lists " + ", ".join(f"{counts[n]} /{n} (in {describe(told[n])})" for n in extra)
                      + ": no other stack's (this stack's own, or a process gone without leaving the graph, "
                      "which a participant made now does not find)", file=sys.stderr, flush=True)
            if foreign and foreign_since is None:
                # a node that stopped cleanly may still be listed: its leaving, a datagram, can
                # be missed (once in a suite run beside a real-time stack: the row before's
                # nodes, stopped, listed as another stack), and then it stays until its lease
                # ends. As a node started by hand does (parkact_ros.namesakes), wait that long
                foreign_since = now
                print(f"the graph lists {', '.join(f'{counts[n]} nodes named /{n}' for n in foreign)}: waiting "
                      f"up to {lease_s:.0f} s for the others to leave", file=sys.stderr, flush=True)
            if foreign and now - foreign_since > lease_s:
                domain = os.environ.get("ROS_DOMAIN_ID", "0")
                raise AnotherStackError(
                    f"another stack runs on this ROS domain (ROS_DOMAIN_ID={domain}): the graph lists "
                    + ", ".join(f"{counts[n]} nodes named /{n} (in {describe(told[n])})" for n in foreign)
                    + ", one of each started by this command. Two stacks on one domain take each other's "
                    "samples, commands and service calls, so this one is not brought up (nothing was "
                    "activated). Stop the other one, or give this run a domain of its own: "
                    "ROS_DOMAIN_ID=N parkact ...")
            if not foreign and (all(counts[n] >= seen for n in names) or now > deadline):
                return
            spin_once(0.05)

    def wait_started(self, name: str, deadline: float, spin_once) -> None:
        """Until the managed node of process ``name`` says in its log that it waits for its
        configure (:data:`parkact_ros.managed_node.AWAITING_CONFIGURE`)."""
        from parkact_ros.managed_node import AWAITING_CONFIGURE
        from .lifecycle import LifecycleError
        log = self.log_dir / f"{name}.log"
        while AWAITING_CONFIGURE not in log.read_text(errors="replace"):
            self.check_alive()
            if time.monotonic() > deadline:
                raise LifecycleError(f"{self.node_name(name)}: not started (its log never said "
                                     f"'{AWAITING_CONFIGURE}')")
            spin_once(0.05)

    def _ended_unclean(self, name: str) -> None:
        _UNCLEAN_ENDS.setdefault(self.node_name(name), []).append(time.monotonic())

    def activate_plant(self) -> None:
        self.managed["plant"].activate()

    def check_alive(self):
        for name, p in self.procs.items():
            if p.poll() is not None:
                tail = (self.log_dir / f"{name}.log").read_text()[-2000:]
                raise RuntimeError(f"{name} exited with code {p.returncode}:\n{tail}")

    def kill(self, name: str, sig=signal.SIGKILL):
        p = self.procs[name]
        os.killpg(p.pid, sig)
        p.wait(5)
        self._ended_unclean(name)

    def stop(self, timeout_s: float = 5.0) -> dict[str, int]:
        """SIGINT to every process group (the recorder last, so it sees everything), then
        SIGKILL what is left; returns the exit codes."""
        codes = {}
        order = [n for n in self.procs if n != "recorder"] + (["recorder"] if "recorder" in self.procs else [])
        for group in (order[:-1], order[-1:]) if "recorder" in self.procs else (order,):
            codes.update(self._stop(group, timeout_s))
        return codes

    def _stop(self, names, timeout_s):
        for name in names:
            p = self.procs[name]
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout_s
        codes = {}
        for name in names:
            p = self.procs[name]
            try:
                codes[name] = p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _dump_threads(p)
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass                    # it ended as its threads were dumped
                codes[name] = p.wait()
            if codes[name] < 0:
                self._ended_unclean(name)           # (killed or crashed: it may not have left the graph)
        return codes

    def logs(self) -> dict[str, str]:
        return {n: (self.log_dir / f"{n}.log").read_text() for n in self.procs}

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
        self._tmp.cleanup()
