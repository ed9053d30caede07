"""Helpers for the ROS integration tests: spin until a condition, start a helper process."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy

HERE = Path(__file__).parent


def spin_until(node, cond, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.02)
        if cond():
            return True
    return False


def start_helper(script: str) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, str(HERE / "helpers" / script)], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True, start_new_session=True)
    line = p.stdout.readline()
    assert line.strip() == "ready", line
    return p


def stop(p: subprocess.Popen, timeout_s=5.0) -> int:
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGINT)
    try:
        return p.wait(timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        return p.wait()


def start_stack(stack, node, timeout_s=30.0):
    """Start the stack's processes and bring its managed nodes up (as ``parkact up`` does)."""
    stack.start()
    stack.bring_up(node, lambda t: rclpy.spin_once(node, timeout_sec=t), timeout_s=timeout_s)
    return stack
