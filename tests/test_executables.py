"""Each node is a proper ament executable: layout, start, graph name, clean SIGINT exit."""
import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from parkact_bringup.stack import NODES, Stack
from ros_util import spin_until


@pytest.mark.parametrize("package, name, params", NODES)
def test_ament_layout(package, name, params):
    prefix = Path(get_package_prefix(package))
    assert (prefix / "lib" / package / name).is_file()
    assert os.access(prefix / "lib" / package / name, os.X_OK)
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / package).is_file()
    assert (Path(get_package_share_directory(package)) / "package.xml").is_file()


@contextlib.contextmanager
def started(cmd, probe_name):
    """``cmd`` in a session of its own, and a probe node; whatever is left is killed after."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    rclpy.init()
    node = rclpy.create_node(probe_name)
    try:
        yield proc, node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.mark.parametrize("package, name, params", NODES)
def test_starts_appears_in_graph_and_exits_cleanly_on_sigint(package, name, params):
    stack = Stack(timing="realtime")           # (it holds the parameter overrides' folder)
    with started(stack.command(package, name, params), f"graph_probe_{name}") as (proc, node):
        found = spin_until(node, lambda: name in node.get_node_names(), timeout_s=15)
        assert found, f"{name} not in the graph: {node.get_node_names()}"
        time.sleep(0.3)
        os.killpg(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0, out
    assert "Traceback" not in out, out


def test_bad_parameter_is_a_clear_error_not_a_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("plant:\n  ros__parameters:\n    motor:\n      resistance_ohm: -0.7\n")
    stack = Stack(timing="realtime", extra_params={"plant": [bad]})
    proc = subprocess.run(stack.command(*NODES[0]), capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert "motor.resistance_ohm" in proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout


def _children(pid: int) -> list[int]:
    kids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                kids.append(int(entry))
    return kids


def test_parkact_up_runs_the_nodes_and_ctrl_c_stops_them_all():
    """The installed command, started from inside this (venv) Python as a script or notebook
    would: the nodes come up, and SIGINT (Ctrl-C) stops every one of them."""
    with started([str(Path(sys.prefix) / "bin" / "parkact"), "up"], "up_probe") as (proc, node):
        assert "running" in proc.stdout.readline()
        assert spin_until(node, lambda: {"plant", "controller", "selector"} <= set(node.get_node_names()),
                          timeout_s=20), node.get_node_names()
        nodes = _children(proc.pid)
        assert len(nodes) == 3, nodes
        os.kill(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    assert "stopped ({'plant': 0, 'controller': 0, 'selector': 0})" in out, out
    assert not [pid for pid in nodes if Path(f"/proc/{pid}").exists()]


def test_the_three_nodes_started_by_hand_with_the_shipped_files_are_the_default_stack():
    """``ros2 run parkact_plant plant --ros-args --params-file config/plant.yaml`` and the other
    two, nothing else: the managed nodes activate themselves, the plant runs paced lockstep
    (/clock at the shipped real-time factor), and a shift works as against ``parkact up``."""
    from parkact_common.config import config_path
    from parkact_bringup.stack import executable
    from rosgraph_msgs.msg import Clock
    from parkact_ros.qos import CLOCK_QOS
    # (PARKACT_PARENT_PID: they die with this test process even if it is killed)
    procs = [subprocess.Popen([str(executable(pkg, name)), "--ros-args", "--params-file", str(config_path(file))],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
                              env=dict(os.environ, PARKACT_PARENT_PID=str(os.getpid())))
             for pkg, name, file in NODES]
    rclpy.init()
    node = rclpy.create_node("by_hand_probe")
    clock = []
    node.create_subscription(Clock, "/clock", lambda m: clock.append((time.monotonic(), m.clock.sec + m.clock.nanosec * 1e-9)),
                             CLOCK_QOS)
    try:
        assert spin_until(node, lambda: len(clock) > 200, timeout_s=30), [p.poll() for p in procs]
        out = subprocess.run([sys.executable, "-m", "parkact_cli.main", "shift", "notP"], capture_output=True,
                             text=True, timeout=60)
        assert out.returncode == 0 and out.stdout.startswith("ok: in NOT_P"), out.stdout + out.stderr
        (w0, s0), (w1, s1) = clock[len(clock) // 4], clock[-1]
        # paced at 1.0: never ahead of the wall (the probe's wall times are when it took the
        # samples: up to a few tens of ms late on a busy machine, hence the allowance)
        assert s1 - s0 <= 1.02 * (w1 - w0) + 0.05
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        outs = [p.communicate(timeout=20)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], outs
    assert "paced at 1x real time" in outs[0], outs[0]


def test_the_readme_main_job_parkact_demo_runs_and_writes_its_recording_and_plot(tmp_path):
    """``.venv/bin/parkact demo``, the README's first command (here unpaced): the phase table,
    an MCAP and a PNG under runs/. A session once broke it (an option only `sim` has) and no
    test ran the command itself."""
    out = subprocess.run([sys.executable, "-m", "parkact_cli.main", "demo", "--rtf", "0"], capture_output=True,
                         text=True, timeout=180, cwd=tmp_path, env=dict(os.environ))
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    assert "phase" in out.stdout and "power_loss" in out.stdout, out.stdout[-2000:]
    import re
    mcap = Path(re.search(r"recorded to (\S+\.mcap)", out.stdout).group(1))
    png = Path(re.search(r"plot written to (\S+\.png)", out.stdout).group(1))
    assert mcap.stat().st_size > 100_000 and png.stat().st_size > 10_000
    mcap.unlink()
    png.unlink()
