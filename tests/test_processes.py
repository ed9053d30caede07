"""``parkact up`` as a service manager or a terminal treats it: every signal that stops it stops
the nodes it started, a SIGKILL of the launcher included; "running" only once they are active."""
import os
import signal
import subprocess
import sys
import time

import pytest

CLI = [sys.executable, "-m", "parkact_cli.main"]


def _node_pids(marker: str) -> list[int]:
    out = subprocess.run(["pgrep", "-f", marker], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def _start_up():
    proc = subprocess.Popen(CLI + ["up"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    deadline = time.monotonic() + 60
    lines = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if "running (realtime)" in line:
            return proc, line
        if proc.poll() is not None:
            break
    proc.kill()
    raise AssertionError("".join(lines))


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def _gone(pids, timeout_s=10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        alive = [p for p in pids if os.path.exists(f"/proc/{p}") and
                 "Z" not in open(f"/proc/{p}/stat").read().split()[2]]
        if not alive:
            return True
        time.sleep(0.1)
    return False


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT, signal.SIGKILL])
def test_a_signal_to_parkact_up_stops_every_node_it_started(sig):
    proc, line = _start_up()
    nodes = _children(proc.pid)
    assert len(nodes) == 3, nodes                    # plant, controller, selector
    log_dir = line.rsplit("logs in ", 1)[-1].strip()
    time.sleep(1.0)                                  # the plant's loop starts once a controller is matched
    proc.send_signal(sig)
    proc.wait(30)
    try:
        assert _gone(nodes), f"left running after {sig.name}: {nodes}"
    finally:
        for pid in nodes:                            # never left to disturb the tests after this one
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    if sig != signal.SIGKILL:
        # the logs stay where the message said, with the plant's loop figures
        assert os.path.isfile(os.path.join(log_dir, "plant.log"))
        assert "real-time loop" in open(os.path.join(log_dir, "plant.log")).read()
