"""Every parkact message, service and action type round-trips across two processes over DDS."""
import math

import pytest
import rclpy
from parkact_msgs.action import Shift
from parkact_msgs.msg import ActuatorStatus, Current, GearRequest, MotorCommand, PlantState
from parkact_msgs.srv import InjectFault
from rclpy.action import ActionClient

from parkact_common.codes import FaultBit, Gear, State
from parkact_ros.services import call_service
from ros_util import spin_until, start_helper, stop


@pytest.fixture(scope="module")
def peer():
    p = start_helper("echo_peer.py")
    rclpy.init()
    node = rclpy.create_node("roundtrip_test")
    yield node
    node.destroy_node()
    rclpy.try_shutdown()
    assert stop(p) == 0


def filled(cls):
    """A message with every field set to a distinctive non-default value."""
    msg = cls()
    if hasattr(msg, "header"):
        msg.header.stamp.sec = 1234
        msg.header.stamp.nanosec = 567890
        msg.header.frame_id = "rig"
    for k, (name, typ) in enumerate(msg.get_fields_and_field_types().items()):
        if name == "header":
            continue
        if typ == "string":
            setattr(msg, name, f"text-{name}-é")
        elif typ == "boolean":
            setattr(msg, name, True)
        elif typ.startswith("float") or typ == "double":
            setattr(msg, name, -1.25 * (k + 1) + 1e-7)
        elif typ.startswith("uint"):
            setattr(msg, name, 200 + k if typ == "uint8" else 70000 + k)
        elif typ == "builtin_interfaces/Time":
            getattr(msg, name).sec, getattr(msg, name).nanosec = 4321 + k, 98765 + k
        else:
            raise AssertionError(f"untested field type {typ}")
    return msg


@pytest.mark.parametrize("cls", [GearRequest, MotorCommand, Current, ActuatorStatus, PlantState])
def test_message_round_trip(peer, cls):
    node = peer
    name = cls.__name__
    got = []
    pub = node.create_publisher(cls, f"/test/in/{name}", 10)
    sub = node.create_subscription(cls, f"/test/out/{name}", got.append, 10)
    assert spin_until(node, lambda: pub.get_subscription_count() > 0 and sub.get_publisher_count() > 0)
    msg = filled(cls)
    assert spin_until(node, lambda: (pub.publish(msg), bool(got))[1], timeout_s=10)
    assert got[0] == msg
    node.destroy_publisher(pub)
    node.destroy_subscription(sub)


def test_service_round_trip(peer):
    node = peer
    cli = node.create_client(InjectFault, "/test/inject_fault")
    assert cli.wait_for_service(timeout_sec=10)
    req = InjectFault.Request(fault=InjectFault.Request.FAULT_CABLE_BLOCKED, at_time_s=1.75)
    resp = call_service(cli, req, lambda t: rclpy.spin_once(node, timeout_sec=t), timeout_s=10)
    assert resp is not None and resp.success is True
    assert resp.message == f"{InjectFault.Request.FAULT_CABLE_BLOCKED}:1.75"


def test_action_round_trip(peer):
    node = peer
    client = ActionClient(node, Shift, "/test/shift")
    assert client.wait_for_server(timeout_sec=10)
    feedback = []
    fut = client.send_goal_async(Shift.Goal(gear=1), feedback_callback=lambda f: feedback.append(f.feedback))
    rclpy.spin_until_future_complete(node, fut, timeout_sec=10)
    handle = fut.result()
    assert handle.accepted
    res = handle.get_result_async()
    rclpy.spin_until_future_complete(node, res, timeout_sec=10)
    r = res.result().result
    assert (r.success, r.gear, r.position, r.duration, r.message) == (True, 1, 12.5e-3, 0.125, "gear 1")
    spin_until(node, lambda: bool(feedback), timeout_s=2)
    assert feedback and math.isclose(feedback[0].position, 1.5e-3) and feedback[0].state == 3


def test_core_codes_mirror_the_message_constants():
    for g in Gear:
        assert getattr(GearRequest, f"GEAR_{g.name}") == g.value
    for s in State:
        assert getattr(ActuatorStatus, f"STATE_{s.name}") == s.value
    for f in FaultBit:
        if f:
            assert getattr(ActuatorStatus, f"FAULT_{f.name}") == f.value
