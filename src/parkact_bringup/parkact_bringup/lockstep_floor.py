"""``python -m parkact_bringup.lockstep_floor``: the lockstep loop with nothing in it, the floor the
middleware and the machine set for ``lockstep_rtf``.

Two processes exchange one message each way per control period, as plant and controller do:
a sample (``sensor_msgs/JointState``, the plant's position message) stamped with period k,
and a ``parkact_msgs/MotorCommand`` answering it with the same stamp, with the loop's QoS
(``node.loop_reliability``), its serialization (:mod:`parkact_ros.wire`) and its spin
(:class:`parkact_ros.hot_path.HotPath`), and no physics, control, supervision, /clock or
ground truth. Prints JSON: ``periods``, ``wall_s``, ``rtf`` (simulated periods x period / wall).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time

SAMPLE, COMMAND = "/parkact_bench/floor_sample", "/parkact_bench/floor_command"


def _node(name):
    import rclpy
    import rclpy.executors
    from parkact_msgs.msg import MotorCommand
    from sensor_msgs.msg import JointState

    from parkact_plant.params import load_plant_node_params
    from parkact_ros.hot_path import HotPath
    from parkact_ros.qos import loop_qos
    n = load_plant_node_params()
    node = rclpy.create_node(name)
    node.hot_path = HotPath(node, n.housekeeping_s)
    return node, n, JointState, MotorCommand, lambda writer: loop_qos(n.loop_reliability, writer=writer)


def echo() -> int:
    """The controller's side: answer every sample with a command stamped as it."""
    import rclpy
    import rclpy.executors

    from parkact_ros import wire
    stop = {"now": False}
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, lambda *_: stop.__setitem__("now", True))
    rclpy.init()
    node, _, JointState, MotorCommand, qos = _node("lockstep_floor_echo")
    pub = node.create_publisher(MotorCommand, COMMAND, qos(True))

    def on_sample(data: bytes):
        stamp_s, _ = wire.decode_joint_position(data)
        sec, ns = divmod(int(round(stamp_s * 1e9)), 1_000_000_000)
        pub.publish(wire.encode_motor_command(sec, ns, 0.0, False))
    sub = node.create_subscription(JointState, SAMPLE, on_sample, qos(False), raw=True)
    node.hot_path.subscriptions = [sub]
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    while not stop["now"]:
        node.hot_path.spin(executor)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def drive(periods: int, timeout_s: float = 60.0) -> dict:
    """The plant's side, with the echo in a process of its own: ``periods`` round trips."""
    import rclpy
    import rclpy.executors

    from parkact_ros import wire
    peer = subprocess.Popen([sys.executable, "-m", "parkact_bringup.lockstep_floor", "--echo"],
                            start_new_session=True)
    rclpy.init()
    try:
        node, n, JointState, MotorCommand, qos = _node("lockstep_floor_drive")
        period_ns = int(round(n.control_period_s * 1e9))
        pub = node.create_publisher(JointState, SAMPLE, qos(True))
        state = {"k": 0, "t0": None}

        def send(k):
            sec, ns = divmod(k * period_ns, 1_000_000_000)
            pub.publish(wire.encode_joint_position(sec, ns, b"drive_runner", 0.0))

        def on_command(data: bytes):
            stamp_s, _, _ = wire.decode_motor_command(data)
            if abs(stamp_s * 1e9 - state["k"] * period_ns) < period_ns / 2:
                state["k"] += 1
                if state["k"] == 1:
                    state["t0"] = time.perf_counter()       # from the first answer: discovery excluded
                send(state["k"])
        sub = node.create_subscription(MotorCommand, COMMAND, on_command, qos(False), raw=True)
        node.hot_path.subscriptions = [sub]
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        deadline = time.monotonic() + timeout_s
        last_send = 0.0
        while state["k"] <= periods:
            if state["k"] == 0 and time.monotonic() - last_send > 0.2:
                send(0)                                      # until the echo is there and answers
                last_send = time.monotonic()
            node.hot_path.spin(executor)
            if time.monotonic() > deadline:
                raise TimeoutError(f"lockstep floor: {state['k']} of {periods} periods in {timeout_s:g} s")
        wall = time.perf_counter() - state["t0"]
        node.destroy_node()
        done = state["k"] - 1
        return {"periods": done, "wall_s": wall, "rtf": done * n.control_period_s / wall}
    finally:
        rclpy.try_shutdown()
        os.killpg(peer.pid, signal.SIGTERM)
        peer.wait(10)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m parkact_bringup.lockstep_floor", description=__doc__.split("\n\n")[0])
    ap.add_argument("--periods", type=int, default=2000)
    ap.add_argument("--echo", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.echo:
        return echo()
    print(json.dumps(drive(args.periods)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
