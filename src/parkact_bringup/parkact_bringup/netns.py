"""Two "hosts" on one machine: two network namespaces joined by a veth pair (no ROS here).

The real system runs the plant on the rig's MCU side and the controller elsewhere; this
gives each its own network stack, so DDS crosses a real link that can be cut. Nothing is
written outside the process tree: the namespaces live as long as two holder processes
(``unshare``), inside a user namespace of their own (no root needed where unprivileged
user namespaces are allowed), with addresses only inside them.

Layout (addresses from ``config/twohost.yaml``)::

    host "plant"  [lo, veth-plant 10.211.0.1/24] <--veth--> [veth-ctl 10.211.0.2/24, lo]  host "ctl"

DDS: Fast DDS over UDPv4 only (shared memory would bypass the link), discovery on the
subnet with the peer as a static peer.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from parkact_common.config import config_path
from parkact_ros.fastdds_profile import udp_only_profile


class NamespaceError(RuntimeError):
    """Network namespaces cannot be made here; the message says why."""


@dataclass(frozen=True)
class Host:
    name: str
    pid: int               # the holder process: its namespaces are the host's
    address: str
    device: str

    def prefix(self) -> list[str]:
        """Run a command on this host: in its user and network namespaces, as the same user."""
        try:
            same_user_ns = os.readlink("/proc/self/ns/user") == os.readlink(f"/proc/{self.pid}/ns/user")
        except OSError:
            same_user_ns = False
        # a process may not re-enter the user namespace it is in (EINVAL): then the network one only
        if same_user_ns:
            return ["nsenter", "-t", str(self.pid), "-n", "--"]
        return ["nsenter", "-t", str(self.pid), "-U", "-n", "--preserve-credentials", "--"]


def _run(cmd, what):
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=10)
    if out.returncode != 0:
        raise NamespaceError(f"{what}: {(out.stderr or out.stdout).strip() or f'exit {out.returncode}'}")
    return out.stdout


class TwoHosts:
    """``with TwoHosts() as net:`` ``net.plant``, ``net.ctl``; ``net.link(False)`` cuts the link."""

    def __init__(self, settings: dict | None = None):
        cfg = settings or yaml.safe_load(config_path("twohost.yaml").read_text())
        self.cfg = cfg
        self._holders: list[subprocess.Popen] = []
        self.plant: Host | None = None
        self.ctl: Host | None = None
        self.dir: Path | None = None
        self.profile_file = ""

    @classmethod
    def attach(cls, plant_pid: int, ctl_pid: int, settings: dict | None = None) -> "TwoHosts":
        """The hosts another process made (it holds them; this one only uses them)."""
        net = cls(settings)
        c = net.cfg
        net.plant = Host("plant", plant_pid, c["plant_address"], c["plant_device"])
        net.ctl = Host("ctl", ctl_pid, c["ctl_address"], c["ctl_device"])
        net.profile_file = os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE", "")
        return net

    @staticmethod
    def available() -> tuple[bool, str]:
        for tool in ("unshare", "nsenter", "ip"):
            if shutil.which(tool) is None:
                return False, f"{tool} is not installed (util-linux, iproute2)"
        try:
            with TwoHosts() as _:
                pass
        except NamespaceError as exc:
            return False, str(exc)
        return True, ""

    def __enter__(self):
        try:
            self._create()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc):
        self.close()

    def _holder(self, cmd, what) -> int:
        p = subprocess.Popen(cmd + ["sleep", "infinity"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             start_new_session=True)
        self._holders.append(p)
        # the holder is ready once its network namespace differs from ours
        mine = os.readlink("/proc/self/ns/net")
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            if p.poll() is not None:
                raise NamespaceError(f"{what}: {p.stderr.read().decode().strip() or f'exit {p.returncode}'}")
            try:
                if os.readlink(f"/proc/{p.pid}/ns/net") != mine and \
                        os.readlink(f"/proc/{p.pid}/exe").endswith("sleep"):
                    return p.pid
            except OSError:
                pass
            time.sleep(0.01)
        raise NamespaceError(f"{what}: the namespace holder did not start")

    def _create(self):
        c = self.cfg
        pid_a = self._holder(["unshare", "--user", "--map-root-user", "--net"],
                             "cannot create a user + network namespace (unprivileged user namespaces disabled?)")
        pid_b = self._holder(["nsenter", "-t", str(pid_a), "-U", "--preserve-credentials", "--", "unshare", "--net"],
                             "cannot create the second network namespace")
        self.plant = Host("plant", pid_a, c["plant_address"], c["plant_device"])
        self.ctl = Host("ctl", pid_b, c["ctl_address"], c["ctl_device"])
        _run(self.plant.prefix() + ["ip", "link", "add", self.plant.device, "type", "veth", "peer", "name",
                                    self.ctl.device, "netns", str(pid_b)], "cannot create the veth pair")
        for h in (self.plant, self.ctl):
            pre = h.prefix()
            _run(pre + ["ip", "link", "set", "lo", "up"], f"{h.name}: lo up")
            _run(pre + ["ip", "addr", "add", f"{h.address}/{c['prefix_len']}", "dev", h.device], f"{h.name}: address")
            _run(pre + ["ip", "link", "set", h.device, "up"], f"{h.name}: link up")
            # DDS discovery is multicast: send it over the link
            _run(pre + ["ip", "route", "add", "224.0.0.0/4", "dev", h.device], f"{h.name}: multicast route")
        import tempfile
        self._tmp = tempfile.TemporaryDirectory(prefix="parkact-2h-")
        self.dir = Path(self._tmp.name)
        (self.dir / "fastdds.xml").write_text(udp_only_profile(config_path("fastdds.xml")))
        self.profile_file = str(self.dir / "fastdds.xml")

    def env(self, host: Host) -> dict[str, str]:
        """The DDS environment of a process on ``host``."""
        peer = self.ctl if host is self.plant else self.plant
        return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_STATIC_PEERS": peer.address,
                "FASTRTPS_DEFAULT_PROFILES_FILE": self.profile_file,
                "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}

    def link(self, up: bool) -> None:
        """Cut or restore the link (both ends, as a pulled cable does)."""
        for h in (self.plant, self.ctl):
            _run(h.prefix() + ["ip", "link", "set", h.device, "up" if up else "down"], f"{h.name}: link")
        if up:
            for h in (self.plant, self.ctl):
                subprocess.run(h.prefix() + ["ip", "route", "replace", "224.0.0.0/4", "dev", h.device],
                               capture_output=True, timeout=10)

    def close(self):
        for p in self._holders:
            if p.poll() is None:
                p.kill()
            p.wait()
        self._holders.clear()
        if getattr(self, "_tmp", None) is not None:
            self._tmp.cleanup()
            self._tmp = None
