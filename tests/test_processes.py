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
        # naming the other stack's processes, as their DDS GUIDs tell them
        assert "nodes named /plant (in pid " in said and "/plant" in said.split("nodes named /plant (in pid ", 1)[1], said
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


def _by_hand(config_dir, log_path):
    """``ros2 run parkact_plant plant --ros-args --params-file config/plant.yaml`` with the
    settings of ``config_dir`` (PARKACT_PARENT_PID: it dies with this test process)."""
    from parkact_bringup.stack import executable
    return subprocess.Popen([str(executable("parkact_plant", "plant")), "--ros-args", "--params-file",
                             str(config_dir / "plant.yaml")], stdout=open(log_path, "w"), stderr=subprocess.STDOUT,
                            text=True, start_new_session=True,
                            env=dict(os.environ, PARKACT_CONFIG_DIR=str(config_dir), PARKACT_PARENT_PID=str(os.getpid())))


def _until_said(proc, log_path, text: str, timeout_s: float = 60.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while text not in log_path.read_text():
        if proc.poll() is not None or time.monotonic() > deadline:
            return text in log_path.read_text()
        time.sleep(0.05)
    return True


def test_a_node_started_by_hand_beside_a_namesake_is_refused_unless_it_leaves(tmp_path):
    """A second plant started by hand (``ros2 run``) on the domain of a running one, as the
    launcher would not start a second stack: it waits for the DDS lease (a node killed without
    stopping stays listed that long), then refuses to configure with the reason (exit 2),
    and the running plant goes on. One whose namesake stops during the wait comes up; a stop
    signal during the wait stops it. The
    lease is shortened in a copy of config/ (the test's, 3 s and 60 s)."""
    import shutil

    import yaml

    from parkact_common.config import config_dir
    configs = {}
    for lease_s in (3.0, 60.0):
        d = configs[lease_s] = tmp_path / f"config-{lease_s:.0f}"
        shutil.copytree(config_dir(), d)
        graph = yaml.safe_load((d / "ros_graph.yaml").read_text())
        (d / "ros_graph.yaml").write_text(yaml.safe_dump({**graph, "dds_lease_s": lease_s}))
    logs = {k: tmp_path / f"{k}.log" for k in ("first", "refused", "stopped", "waits")}
    first = _by_hand(config_dir(), logs["first"])
    procs = [first]
    try:
        assert _until_said(first, logs["first"], "active at t="), logs["first"].read_text()
        refused = _by_hand(configs[3.0], logs["refused"])
        procs.append(refused)
        assert refused.wait(60) == 2, logs["refused"].read_text()
        said = logs["refused"].read_text()
        assert "waiting up to 3 s for it to leave" in said and "another /plant runs on this ROS domain" in said, said
        assert "active at t=" not in said, said
        assert first.poll() is None and "inactive" not in logs["first"].read_text(), logs["first"].read_text()
        # a stop signal during the wait ends it at once (a service manager's SIGTERM)
        stopped = _by_hand(configs[60.0], logs["stopped"])
        procs.append(stopped)
        assert _until_said(stopped, logs["stopped"], "waiting up to 60 s for it to leave"), logs["stopped"].read_text()
        os.killpg(stopped.pid, signal.SIGTERM)
        assert stopped.wait(10) == 0 and "active at t=" not in logs["stopped"].read_text(), logs["stopped"].read_text()
        waits = _by_hand(configs[60.0], logs["waits"])
        procs.append(waits)
        assert _until_said(waits, logs["waits"], "waiting up to 60 s for it to leave"), logs["waits"].read_text()
        os.killpg(first.pid, signal.SIGTERM)
        assert first.wait(30) == 0, logs["first"].read_text()
        assert _until_said(waits, logs["waits"], "active at t=", 30), logs["waits"].read_text()
        assert "has left the graph" in logs["waits"].read_text()
        os.killpg(waits.pid, signal.SIGTERM)
        assert waits.wait(30) == 0, logs["waits"].read_text()
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)


def test_a_fast_dds_guid_names_its_host_and_process():
    from parkact_ros.namesakes import participant_process
    # vendor 01 0f (eProsima), host 78 fd, pid 22353 = 0x5751 little-endian, random, participant id
    assert participant_process(bytes.fromhex("010f78fd5157789900000000" "00001303")) == (b"\x78\xfd", 22353)
    assert participant_process(bytes.fromhex("010178fd5157789900000000" "00001303")) is None    # RTI's
    assert participant_process(b"\x01\x0f") is None


def test_a_node_dead_without_leaving_the_graph_is_no_other_stack(tmp_path, capfd):
    """A selector started by hand and killed (SIGKILL: a crash; a clean stop whose leaving
    datagram was lost is the same) stays listed for its DDS lease (20 s) to a participant that
    saw it live. A stack this process brings up then is not refused as beside another stack,
    nor held for the lease: the dead one's GUID names a process of this host that is gone, and
    a participant made now does not find it. The refusals' helpers say which process each
    listed node is in."""
    import rclpy

    from parkact_bringup.stack import Stack, executable
    from parkact_common.config import config_path
    from parkact_ros.namesakes import listed_afresh, listed_in
    from ros_util import spin_until, start_stack
    rclpy.init()
    node = rclpy.create_node("ghost_probe")
    st = by_hand = None
    try:
        log = tmp_path / "by_hand.log"
        by_hand = subprocess.Popen([str(executable("parkact_selector", "selector")), "--ros-args", "--params-file",
                                    str(config_path("selector.yaml"))], stdout=open(log, "w"),
                                   stderr=subprocess.STDOUT, start_new_session=True,
                                   env=dict(os.environ, PARKACT_PARENT_PID=str(os.getpid())))

        def selectors():
            return sum(n == "selector" for n, _ in node.get_node_names_and_namespaces())
        assert spin_until(node, lambda: selectors() == 1 and "serving" in log.read_text(), 30), log.read_text()
        [live] = listed_in(node, "selector")
        assert live.state == "live" and by_hand.pid in live.pids and f"pid {by_hand.pid} (" in str(live), live
        assert listed_afresh(["selector"]) == {"selector": 1}   # a participant made now finds it
        os.killpg(by_hand.pid, signal.SIGKILL)
        by_hand.wait(10)
        spin_until(node, lambda: False, 0.5)
        assert selectors() == 1, "the killed selector left the graph at once: nothing to test"
        [gone] = listed_in(node, "selector")
        assert gone.state == "gone" and gone.guid_prefix == live.guid_prefix and "a process gone" in str(gone), gone
        assert listed_afresh(["selector"]) is None              # ... and does not find it dead
        capfd.readouterr()
        (tmp_path / "stack").mkdir()
        st = Stack(log_dir=tmp_path / "stack")
        start_stack(st, node)
        err = capfd.readouterr().err
        assert "waiting up to" not in err and "no other stack's" in err and "a process gone" in err, err
        assert selectors() >= 1 and st.managed
    finally:
        if by_hand is not None and by_hand.poll() is None:
            os.killpg(by_hand.pid, signal.SIGKILL)
        if st is not None:
            st.stop()
        node.destroy_node()
        rclpy.try_shutdown()


def test_a_selector_started_by_hand_beside_another_is_refused_before_it_subscribes(tmp_path):
    """The selector is not managed: made, it would take gear requests at once and send the
    controller a Shift goal for each, as the one running does. Started by hand beside another
    it waits out the lease (3 s in the test's copy of config/), then refuses to start (exit 2)
    without having served a goal; the running one goes on. The launcher's selector
    (``check_namesakes: false``) makes no such check: its domain was checked before."""
    import shutil

    import yaml

    from parkact_bringup.stack import executable
    from parkact_common.config import config_dir
    d = tmp_path / "config"
    shutil.copytree(config_dir(), d)
    graph = yaml.safe_load((d / "ros_graph.yaml").read_text())
    (d / "ros_graph.yaml").write_text(yaml.safe_dump({**graph, "dds_lease_s": 3.0}))

    def selector(log_path):
        return subprocess.Popen([str(executable("parkact_selector", "selector")), "--ros-args", "--params-file",
                                 str(d / "selector.yaml")], stdout=open(log_path, "w"), stderr=subprocess.STDOUT,
                                text=True, start_new_session=True,
                                env=dict(os.environ, PARKACT_CONFIG_DIR=str(d), PARKACT_PARENT_PID=str(os.getpid())))
    first_log, second_log = tmp_path / "first.log", tmp_path / "second.log"
    first = selector(first_log)
    procs = [first]
    try:
        assert _until_said(first, first_log, "serving /parkact/shift"), first_log.read_text()
        second = selector(second_log)
        procs.append(second)
        assert second.wait(60) == 2, second_log.read_text()
        said = second_log.read_text()
        assert "another /selector runs on this ROS domain" in said and "one does not start" in said, said
        assert "serving /parkact/shift" not in said, said
        assert first.poll() is None, first_log.read_text()
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
                p.wait(30)
