"""``python -m parkact_bringup.lockstep_floor``: the lockstep loop with nothing in it, the floor the
middleware and the machine set for ``lockstep_rtf``.

Two processes exchange one message each way per control period, as plant and controller do:
a sample (``sensor_msgs/JointState``, the plant's position message) stamped with period k,
and a ``parkact_msgs/MotorCommand`` answering it with the same stamp, with the loop's QoS
(``node.loop_reliability``), its serialization (:mod:`parkact_ros.wire`) and its spin
(:class:`parkact_ros.hot_path.HotPath`), and no physics, control, supervision, /clock or
ground truth. Prints JSON: ``periods``, ``wall_s``, ``rtf`` (simulated periods x period / wall).

``--messages stack``: the same loop with the stack's messages and no physics or control: the
plant's side sends the three loop samples (supply, current, position) and the ground truth
(``PlantState``) each period, and the other side answers once all three samples of the period
are in. Against this floor the stack's gap is its physics, control and supervision alone.

``--messages combined``: what one sample topic carrying all three readings would give (a design
study: the contract has three). The plant's side sends the sample the other side answers first,
then the supply, current and ground truth, which a third process reads as a recorder would.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time

from parkact_common.parent import child_env
from parkact_ros.node_main import init_keeping_our_handlers

SAMPLE, COMMAND = "/parkact_bench/floor_sample", "/parkact_bench/floor_command"
CURRENT, SUPPLY, TRUTH = "/parkact_bench/floor_current", "/parkact_bench/floor_supply", "/parkact_bench/floor_truth"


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


def echo(messages: str = "one") -> int:
    """The controller's side: answer every sample (with ``messages`` "stack", every period's
    three) with a command stamped as it."""
    import rclpy
    import rclpy.executors

    from parkact_ros import wire
    stop = {"now": False}
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, lambda *_: stop.__setitem__("now", True))
    init_keeping_our_handlers()
    node, _, JointState, MotorCommand, qos = _node("lockstep_floor_echo")
    pub = node.create_publisher(MotorCommand, COMMAND, qos(True))

    from parkact_msgs.msg import Current, SupplyVoltage
    stamps = {}
    needed = 3 if messages == "stack" else 1

    def on(stamp_s):
        stamps[stamp_s] = stamps.get(stamp_s, 0) + 1
        if stamps[stamp_s] == needed:
            del stamps[stamp_s]
            sec, ns = divmod(int(round(stamp_s * 1e9)), 1_000_000_000)
            pub.publish(wire.encode_motor_command(sec, ns, 0.0, False))
    subs = [node.create_subscription(JointState, SAMPLE, lambda d: on(wire.decode_joint_position(d)[0]), qos(False),
                                     raw=True)]
    if messages == "stack":
        subs += [node.create_subscription(Current, CURRENT, lambda d: on(wire.decode_current(d)[0]), qos(False),
                                          raw=True),
                 node.create_subscription(SupplyVoltage, SUPPLY, lambda d: on(wire.decode_supply_voltage(d)[0]),
                                          qos(False), raw=True)]
    node.hot_path.subscriptions = subs
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    while not stop["now"]:
        node.hot_path.spin(executor)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def truth_reader(messages: str = "stack") -> int:
    """The ground truth's reader (with ``messages`` "combined", the supply's and the current's
    too): takes them raw, in batches, as the scenario runner does."""
    import rclpy
    from parkact_msgs.msg import Current, PlantState, SupplyVoltage

    from parkact_ros.hot_path import drain
    from parkact_ros.qos import TRUTH_QOS
    stop = {"now": False}
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, lambda *_: stop.__setitem__("now", True))
    init_keeping_our_handlers()
    node, _, _, _, qos = _node("lockstep_floor_truth")
    subs = [node.create_subscription(PlantState, TRUTH, lambda _: None, TRUTH_QOS, raw=True)]
    if messages == "combined":
        subs += [node.create_subscription(Current, CURRENT, lambda _: None, qos(False), raw=True),
                 node.create_subscription(SupplyVoltage, SUPPLY, lambda _: None, qos(False), raw=True)]
    while not stop["now"]:
        drain(subs)
        time.sleep(0.01)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def drive(periods: int, timeout_s: float = 60.0, messages: str = "one") -> dict:
    """The plant's side, with the echo in a process of its own: ``periods`` round trips."""
    import rclpy
    import rclpy.executors

    from parkact_ros import wire
    stack_messages = messages != "one"
    peer = subprocess.Popen([sys.executable, "-m", "parkact_bringup.lockstep_floor", "--echo",
                             "--messages", messages], start_new_session=True, env=child_env())
    # the truth has its reader in a third process, as a scenario runner or a recorder is one
    truth_reader = (subprocess.Popen([sys.executable, "-m", "parkact_bringup.lockstep_floor", "--truth-reader",
                                      "--messages", messages], start_new_session=True, env=child_env())
                    if stack_messages else None)
    rclpy.init()
    try:
        node, n, JointState, MotorCommand, qos = _node("lockstep_floor_drive")
        period_ns = int(round(n.control_period_s * 1e9))
        from parkact_msgs.msg import Current, PlantState, SupplyVoltage
        from parkact_ros.qos import TRUTH_QOS
        pub = node.create_publisher(JointState, SAMPLE, qos(True))
        if stack_messages:
            pub_cur = node.create_publisher(Current, CURRENT, qos(True))
            pub_sup = node.create_publisher(SupplyVoltage, SUPPLY, qos(True))
            pub_truth = node.create_publisher(PlantState, TRUTH, TRUTH_QOS)
        state = {"k": 0, "t0": None}

        def send(k):
            sec, ns = divmod(k * period_ns, 1_000_000_000)
            if messages == "combined":
                pub.publish(wire.encode_joint_position(sec, ns, b"drive_runner", 0.0))     # what is answered
            if stack_messages:
                pub_sup.publish(wire.encode_supply_voltage(sec, ns, 12.0))
                pub_cur.publish(wire.encode_current(sec, ns, 0.0))
            if messages != "combined":
                pub.publish(wire.encode_joint_position(sec, ns, b"drive_runner", 0.0))
            if stack_messages:
                pub_truth.publish(wire.encode_plant_state(sec, ns, *(0.0,) * 8, False, False, False, 0.0, 0, 0.0))

        def on_command(data: bytes):
            stamp_s = wire.decode_motor_command(data)[0]
            # one spin may take several answers in: past the last period nothing more is sent
            if state["k"] <= periods and abs(stamp_s * 1e9 - state["k"] * period_ns) < period_ns / 2:
                state["k"] += 1
                if state["k"] == 1:
                    state["t0"] = time.perf_counter()       # from the first answer: discovery excluded
                if state["k"] <= periods:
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
        for p in (peer, truth_reader):
            if p is not None:
                os.killpg(p.pid, signal.SIGTERM)
                p.wait(10)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m parkact_bringup.lockstep_floor", description=__doc__.split("\n\n")[0])
    ap.add_argument("--periods", type=int, default=2000)
    ap.add_argument("--messages", choices=("one", "stack", "combined"), default="one",
                    help="one message each way (the floor), the stack's messages, or one sample topic answered "
                         "with the stack's other messages beside it (see the module's docstring)")
    ap.add_argument("--echo", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--truth-reader", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    from parkact_common.parent import die_with_parent
    die_with_parent()                         # started by a command: ends with it
    from parkact_ros.node_main import use_parkact_middleware
    use_parkact_middleware()                                  # the loop's transport, as the nodes'
    if args.truth_reader:
        return truth_reader(args.messages)
    if args.echo:
        return echo(args.messages)
    print(json.dumps(drive(args.periods, messages=args.messages)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
