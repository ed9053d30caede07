"""A second process for the round-trip tests: echoes every parkact message type back,
serves InjectFault and the Shift action with answers derived from the request."""
import sys
import time

import rclpy
from parkact_msgs.action import Shift
from parkact_msgs.msg import ActuatorStatus, Current, GearRequest, MotorCommand, PlantState
from parkact_msgs.srv import InjectFault
from rclpy.action import ActionServer
from rclpy.node import Node

TYPES = {"GearRequest": GearRequest, "MotorCommand": MotorCommand, "Current": Current,
         "ActuatorStatus": ActuatorStatus, "PlantState": PlantState}


class Echo(Node):
    def __init__(self):
        super().__init__("echo_peer")
        self.pubs = {}
        for name, cls in TYPES.items():
            self.pubs[name] = self.create_publisher(cls, f"/test/out/{name}", 10)
            self.create_subscription(cls, f"/test/in/{name}", lambda m, n=name: self.pubs[n].publish(m), 10)
        self.create_service(InjectFault, "/test/inject_fault", self.on_srv)
        self.action = ActionServer(self, Shift, "/test/shift", self.execute)

    def on_srv(self, req, resp):
        resp.success = req.fault == InjectFault.Request.FAULT_CABLE_BLOCKED
        resp.message = f"{req.fault}:{req.at_time_s!r}"
        return resp

    def execute(self, handle):
        fb = Shift.Feedback()
        fb.position = handle.request.gear * 1.5e-3
        fb.state = handle.request.gear + 2
        # a few times over half a second: a client whose feedback reader the server has not
        # matched yet (discovery, on a busy machine) still gets one; the test checks the first
        for _ in range(10):
            handle.publish_feedback(fb)
            time.sleep(0.05)
        handle.succeed()
        r = Shift.Result()
        r.success = True
        r.gear = handle.request.gear
        r.position = 12.5e-3
        r.duration = 0.125
        r.message = f"gear {handle.request.gear}"
        return r


def main():
    rclpy.init()
    node = Echo()
    print("ready", flush=True)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
