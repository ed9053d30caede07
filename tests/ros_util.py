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


HELD_MISSED_FRAC = 0.01      # a 1 kHz loop that missed more of its periods did not hold real time


def require_real_time(duration_s: float = 1.0, max_missed_frac: float = HELD_MISSED_FRAC, max_p99_s: float = 0.5e-3):
    """Skip, saying why, when this machine cannot hold a 1 kHz loop right now: the real-time
    plant's loop without ROS (``parkact bench floor``) missed more than ``max_missed_frac`` of
    its periods, or ran its p99 later than ``max_p99_s`` (a shared machine, another real-time
    process busy beside the tests). A real-time test's bounds hold only where its floor does."""
    import pytest

    from parkact_bringup.bench_ros import loop_floor
    f = loop_floor(duration_s)
    if f["missed"] > max_missed_frac * f["ticks"] or f["p99_s"] > max_p99_s:
        pytest.skip(f"this machine cannot hold a 1 kHz loop now: the same loop without ROS missed {f['missed']} "
                    f"of {f['ticks']} periods, p99 {f['p99_s'] * 1e3:.2f} ms ({f.get('priority', '?')})")


def start_stack(stack, node, timeout_s=60.0):
    """Start the stack's processes and bring its managed nodes up (as ``parkact up`` does)."""
    stack.start()
    stack.bring_up(node, lambda t: rclpy.spin_once(node, timeout_sec=t), timeout_s=timeout_s)
    return stack


#: the controller's words for a stall: no sample for the timeout, or two samples too far apart
STALLS = ("no measurement for", "ms apart, more than the")


def is_stall(message: str) -> bool:
    return any(s in message for s in STALLS)


def past_one_stall(attempt, stall_of, between=lambda: None):
    """The rule of :func:`shift_past_one_stall` for any ``attempt()``: ``stall_of(result)`` names
    the stall that spoiled it (None: it stands); one stall runs ``between()`` and the attempt
    once more; a second is the result, and skips beside a floor that misses its own periods
    right then (:func:`require_real_time`). Returns (result, the stalls' names)."""
    stalls = []
    while True:
        r = attempt()
        why = stall_of(r)
        if why is None:
            return r, stalls
        if stalls:
            require_real_time()
            return r, stalls
        stalls.append(why)
        between()


def refused_goal_result(status, gear):
    """A Shift goal the selector refused, as the result :func:`shift_past_one_stall` reads. The
    selector refuses while the controller is in FAULT, so a stall latched while READY between
    two shifts (beside a real-time stack and the suite, the plant missing 360 of 7212 periods)
    comes back as a refusal: it is a stall like one during a shift. Any other refusal fails."""
    from parkact_common.codes import State
    from parkact_msgs.action import Shift
    assert status is not None and status.state == State.FAULT and is_stall(status.message), (gear, status)
    return Shift.Result(success=False, gear=status.gear, position=status.position, duration=float("nan"),
                        message=f"refused: the controller is in FAULT: {status.message}")


def shift_past_one_stall(shift, reset):
    """Real time on this shared VM: a process descheduled beyond the controller's measurement
    timeout (50 ms of wall time) latches FAULT_MEASUREMENT_TIMEOUT, as it must on a car.
    Such a fault is reset (as a user would) and the shift tried once more; any other failure,
    or a second stall, is the result; a second stall beside a floor that misses its own periods
    right then (:func:`require_real_time`) is the machine's, and skips. Returns (result, the
    stalls' messages)."""
    return past_one_stall(shift, lambda r: r.message if not r.success and is_stall(r.message) else None, reset)


def exits_report(codes: dict, stack) -> str:
    """For an assertion on a stack's exit codes: each process that did not exit 0, with its log's
    end (a -9 is one the stack had to kill after its grace time)."""
    logs = stack.logs()
    return "\n".join(f"{n} exited {c}; its log ends:\n{logs.get(n, '')[-2500:]}" for n, c in codes.items() if c != 0)
