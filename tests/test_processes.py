"""``parkact up`` and ``parkact sim`` as a service manager or a terminal treats them: every signal
that stops them stops the nodes they started, a SIGKILL of the launcher included; "running"
only once the nodes are active."""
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


def _start(args, ready: str):
    proc = subprocess.Popen(CLI + args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    deadline = time.monotonic() + 60
    lines = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if ready in line:
            return proc, line
        if proc.poll() is not None:
            break
    proc.kill()
    raise AssertionError("".join(lines))


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def _alive(pid: int) -> bool:
    try:
        return "Z" not in open(f"/proc/{pid}/stat").read().split()[2]
    except OSError:
        return False


def _gone(pids, timeout_s=10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if not any(_alive(p) for p in pids):
            return True
        time.sleep(0.1)
    return False


def _assert_gone(pids, sig, describe=str) -> None:
    """Every one of ``pids`` ends within 10 s of ``sig``; each is killed afterwards either way,
    never left to disturb the tests after this one."""
    try:
        assert _gone(pids), f"left running after {sig.name}: {[describe(p) for p in pids if _alive(p)]}"
    finally:
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT, signal.SIGKILL])
def test_a_signal_to_parkact_up_stops_every_node_it_started(sig):
    proc, line = _start(["up"], "running (paced lockstep")
    nodes = _children(proc.pid)
    assert len(nodes) == 3, nodes                    # plant, controller, selector
    log_dir = line.rsplit("logs in ", 1)[-1].strip()
    time.sleep(1.0)                                  # the plant's loop starts once a controller is matched
    proc.send_signal(sig)
    proc.wait(30)
    _assert_gone(nodes, sig)
    if sig != signal.SIGKILL:
        # the logs stay where the message said, with the plant's loop figures
        assert os.path.isfile(os.path.join(log_dir, "plant.log"))
        assert "paced at 1x: achieved" in open(os.path.join(log_dir, "plant.log")).read()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_a_signal_to_parkact_sim_mid_run_stops_every_node_it_started(sig, tmp_path):
    # paced at 1x, the 4 s scenario is still running when the signal comes
    proc, _ = _start(["sim", "--scenario", "shift_cycle", "--record", str(tmp_path / "r.mcap")], "READY")
    nodes = _children(proc.pid)
    assert len(nodes) == 4, nodes                    # recorder, plant, controller, selector
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=30)
    _assert_gone(nodes, sig)
    if sig == signal.SIGTERM:
        assert proc.returncode == 130, out
        assert "interrupted; the nodes are stopped" in out, out
        # what was recorded up to the signal is a readable bag with its summary
        rep = subprocess.run(CLI + ["report", str(tmp_path / "r.mcap")], capture_output=True, text=True, timeout=60)
        assert rep.returncode == 0, rep.stdout + rep.stderr


def _descendants(pid: int) -> list[int]:
    found, todo = [], [pid]
    while todo:
        kids = _children(todo.pop())
        found += kids
        todo += kids
    return found


def _cmdline(pid: int) -> str:
    try:
        return open(f"/proc/{pid}/cmdline").read().replace("\0", " ")
    except OSError:
        return ""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_a_signal_to_a_benchmark_stops_the_processes_its_floors_started(sig):
    # the machine's real-time floor is a process of the bench's own, running for a minute here:
    # the signal must end it (SIGTERM: the bench stops it; SIGKILL: it dies with the bench)
    proc = subprocess.Popen(CLI + ["bench", "stack", "--json", "--rounds", "1", "--duration", "60"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    tree = []
    while time.monotonic() < deadline and proc.poll() is None:
        tree = _descendants(proc.pid)
        if any("parkact_sim.loop_floor" in _cmdline(p) for p in tree):
            break
        time.sleep(0.1)
    else:
        proc.kill()
        raise AssertionError(f"no loop floor seen running (exit {proc.poll()}): {proc.stderr.read()[-2000:]}")
    proc.send_signal(sig)
    proc.wait(30)
    _assert_gone(tree, sig, _cmdline)
    if sig == signal.SIGTERM:
        assert proc.returncode == 128 + signal.SIGTERM, proc.stderr.read()[-2000:]


def test_a_second_stack_on_the_same_domain_is_refused_and_the_first_runs_on(tmp_path):
    """A ``parkact sim`` started beside a running ``parkact up`` on the same ROS domain would
    take the other stack's samples and commands (a bench so configured the running stack's
    controller instead of its own): it is refused with the reason, its nodes stopped, the
    recording it had begun (of the other stack's topics) deleted, and the running stack goes on
    as before."""
    proc, line = _start(["up"], "running (paced lockstep")
    log_dir = line.rsplit("logs in ", 1)[-1].strip()
    try:
        bag = tmp_path / "refused.mcap"
        out = subprocess.run(CLI + ["sim", "--scenario", "shift_cycle", "--record", str(bag)], capture_output=True,
                             text=True, timeout=120)
        said = out.stdout + out.stderr
        assert out.returncode != 0, said
        assert "another stack runs on this ROS domain" in said and "ROS_DOMAIN_ID=N" in said, said
        # what its recorder took before the refusal was the other stack's traffic: not left as this run's
        assert not bag.exists(), said
        assert proc.poll() is None, proc.stdout.read()
        # the running stack still shifts on request, and nothing of the refused one faulted it
        shift = subprocess.run(CLI + ["shift", "notP"], capture_output=True, text=True, timeout=60)
        assert shift.returncode == 0 and shift.stdout.startswith("ok: in NOT_P"), shift.stdout + shift.stderr
        controller_log = open(os.path.join(log_dir, "controller.log")).read()
        assert "FAULT" not in controller_log, controller_log[-2000:]
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(30)
