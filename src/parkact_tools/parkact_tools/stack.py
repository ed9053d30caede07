"""Start the three nodes as separate processes (their ament executables) and stop them cleanly."""
from __future__ import annotations

import os
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import yaml

from parkact_common.config import config_path

NODES = (("parkact_plant", "plant", "plant.yaml"),
         ("parkact_controller", "controller", "controller.yaml"),
         ("parkact_selector", "selector", "selector.yaml"))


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


def write_overrides(node: str, params: dict, directory: Path) -> Path:
    path = directory / f"{node}-overrides.yaml"
    path.write_text(yaml.safe_dump({node: {"ros__parameters": params}}))
    return path


class Stack:
    """The plant, controller and selector processes.

    ``overrides`` maps a node name to nested parameter overrides; ``timing`` is the plant's
    ``lockstep`` or ``realtime``.
    """

    def __init__(self, timing: str = "lockstep", overrides: dict | None = None, extra_params: dict | None = None,
                 log_dir: Path | None = None, wait_for_start: bool = True, record: Path | None = None,
                 placement: dict | None = None, record_topics=()):
        """``placement`` maps a process name to ``(command prefix, extra environment)``: where it
        runs (e.g. ``nsenter`` into another host's namespaces, see ``netns``)."""
        self.placement = placement or {}
        self.record_topics = list(record_topics)
        self.timing = timing
        self.overrides = overrides or {}
        self.extra_params = extra_params or {}
        self.procs: dict[str, subprocess.Popen] = {}
        self._tmp = tempfile.TemporaryDirectory(prefix="parkact-")
        self.log_dir = Path(log_dir) if log_dir else Path(self._tmp.name)
        self.wait_for_start = wait_for_start
        self.record = Path(record) if record else None

    def command(self, package: str, name: str, file: str) -> list[str]:
        cmd = [str(executable(package, name)), "--ros-args", "--params-file", str(config_path(file))]
        for extra in self.extra_params.get(name, []):
            cmd += ["--params-file", str(extra)]
        over = dict(self.overrides.get(name, {}))
        if name == "plant":
            node = dict(over.get("node", {}))
            node.setdefault("timing", self.timing)
            if self.timing == "lockstep":
                node.setdefault("wait_for_start", self.wait_for_start)
            over["node"] = node
        if name == "controller" and self.timing == "realtime":
            # the plant keeps wall time: measurements that stop for a few periods mean it is gone,
            # and the controller must answer within its watchdog however loaded the machine is
            from parkact_common.params_io import load_params
            node = dict(over.get("node", {}))
            ctl_node = load_params([config_path(file), *self.extra_params.get(name, [])], name)["node"]
            node.setdefault("measurement_stale_wall_s", ctl_node["realtime_measurement_stale_wall_s"])
            node.setdefault("fifo_priority", ctl_node["realtime_fifo_priority"])
            over["node"] = node
        if over:
            cmd += ["--params-file", str(write_overrides(name, over, Path(self._tmp.name)))]
        return cmd

    def start(self, names=None):
        if self.record is not None:
            cmd = [str(executable("parkact_tools", "recorder")), "--ros-args", "-p", f"output:={self.record}"]
            if self.record_topics:
                cmd += ["-p", "topics:=[" + ",".join(self.record_topics) + "]"]
            self.start_process("recorder", cmd)
        for package, name, file in NODES:
            if names and name not in names:
                continue
            self.start_process(name, self.command(package, name, file))
        return self

    def start_process(self, name, cmd):
        log = open(self.log_dir / f"{name}.log", "w")
        prefix, host_env = self.placement.get(name, ([], {}))
        # logs line by line: a node's log file is read while it runs, and after a crash
        env = dict(os.environ, RCUTILS_LOGGING_BUFFERED_STREAM="0", PYTHONUNBUFFERED="1", **host_env)
        self.procs[name] = subprocess.Popen([*prefix, *cmd], stdout=log, stderr=subprocess.STDOUT,
                                            start_new_session=True, env=env)

    def check_alive(self):
        for name, p in self.procs.items():
            if p.poll() is not None:
                tail = (self.log_dir / f"{name}.log").read_text()[-2000:]
                raise RuntimeError(f"{name} exited with code {p.returncode}:\n{tail}")

    def kill(self, name: str, sig=signal.SIGKILL):
        p = self.procs[name]
        os.killpg(p.pid, sig)
        p.wait(5)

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
                os.killpg(p.pid, signal.SIGKILL)
                codes[name] = p.wait()
        return codes

    def logs(self) -> dict[str, str]:
        return {n: (self.log_dir / f"{n}.log").read_text() for n in self.procs}

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
        self._tmp.cleanup()
