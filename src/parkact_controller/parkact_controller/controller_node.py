"""ROS 2 node wrapping the controller core: ``ros2 run parkact_controller controller``.

Event-driven like the rig's MCU on its ADC interrupt: once position and current of the same
stamp have arrived it runs one control period and publishes the motor command with that
stamp (in lockstep, the plant steps on it). Gear commands are applied at their stamp
(0 = now), so scheduled scenario requests land on an exact period. A steady-clock timer
publishes the status at >= 20 Hz and watches for measurements that stop coming.
"""
from __future__ import annotations

import struct
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from parkact_msgs.msg import ActuatorStatus, Current, GearRequest, MotorCommand
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from parkact_common import ros_cdr as cdr
from parkact_common.codes import FaultBit, fault_names
from parkact_common.config import config_path
from parkact_common.deadline import set_fifo_priority
from parkact_common.params_io import ParameterError, load_params
from parkact_common.ros import (CONTROL_PUB_QOS, CONTROL_QOS, REQUEST_QOS, STATUS_QOS, declare_nested, diagnostics, drain,
                                read_nested, run_node, s_to_sec_nanosec, s_to_stamp, stamp_to_s)

from .actuator import ActuatorController
from .params import NODE_NAME, parse_controller_params


class ControllerNode(Node):
    def __init__(self):
        super().__init__(NODE_NAME)
        defaults = load_params([config_path("controller.yaml")], NODE_NAME)
        declare_nested(self, defaults)
        names = [n for n in self._parameters if n != "use_sim_time"]
        raw = read_nested(self, names)
        self.params = parse_controller_params(raw)
        node = raw.get("node", {})
        self.stale_wall_s = float(node["measurement_stale_wall_s"])
        if not 0.0 < self.stale_wall_s <= 60.0:
            raise ParameterError(f"parameter 'node.measurement_stale_wall_s' = {self.stale_wall_s} outside (0, 60] s")
        fifo_priority = int(node["fifo_priority"])
        if not 0 <= fifo_priority <= 99:
            raise ParameterError(f"parameter 'node.fifo_priority' = {fifo_priority} outside [0, 99]")
        self.ctl = ActuatorController(self.params)
        # the executor (services, timers, the other subscriptions) runs this often beside the hot path
        self.housekeeping_s = float(node["housekeeping_s"])
        if not 1e-4 <= self.housekeeping_s <= 0.05:
            raise ParameterError(f"parameter 'node.housekeeping_s' = {self.housekeeping_s} outside [1e-4, 0.05] s")
        self.pos = None          # (value, stamp)
        self.cur = None
        self.last_t = None
        self.last_meas_wall = time.monotonic()
        self.pending: list[tuple[float, int, str]] = []
        self._last_status_key = None
        self._plant_listens = False

        self.pub_cmd = self.create_publisher(MotorCommand, "/parkact/motor_command", CONTROL_PUB_QOS)
        self.pub_status = self.create_publisher(ActuatorStatus, "/parkact/status", STATUS_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # the loop's messages go in and out serialized (parkact_common.ros_cdr): rclpy's conversion
        # to and from Python objects was a fifth of a lockstep period
        self.drained_subscriptions = [
            self.create_subscription(JointState, "/parkact/position", self.on_position, CONTROL_QOS, raw=True),
            self.create_subscription(Current, "/parkact/current", self.on_current, CONTROL_QOS, raw=True)]
        self.bad_measurements = 0
        self.create_subscription(GearRequest, "/parkact/gear_command", self.on_gear, REQUEST_QOS)
        self.create_service(Trigger, "/parkact/controller/reset", self.on_reset)
        steady = rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME)
        self.create_timer(0.05, self.on_status_timer, clock=steady)
        self.create_timer(max(min(self.stale_wall_s / 10, 0.05), 1e-3), self.on_watchdog, clock=steady)
        self.create_timer(1.0, self.publish_diagnostics, clock=steady)
        # every entity exists now, and with it every middleware thread the scheduling must cover
        priority_note = set_fifo_priority(fifo_priority)
        self.get_logger().info(f"controller: period {self.params.control_period_s * 1e3:.2f} ms, "
                               f"load profile {self.params.load_profile}, {priority_note}")

    # ------------------------------------------------------------------ inputs
    def on_position(self, data: bytes):
        try:
            t, x = cdr.decode_joint_position(data)
        except (struct.error, ValueError):
            return self._bad_measurement("/parkact/position")
        if x is None:
            return None
        self.pos = (x, t)
        self.try_step()

    def on_current(self, data: bytes):
        try:
            t, i = cdr.decode_current(data)
        except (struct.error, ValueError):
            return self._bad_measurement("/parkact/current")
        self.cur = (i, t)
        self.try_step()

    def _bad_measurement(self, topic: str) -> None:
        # DDS checks the type, so only a damaged or truncated sample gets here: it is no
        # measurement, and the stale-measurement watchdog decides if they stop coming
        self.bad_measurements += 1
        if self.bad_measurements == 1 or self.bad_measurements % 1000 == 0:
            self.get_logger().error(f"{topic}: undecodable sample ({self.bad_measurements} so far): ignored")

    def on_gear(self, msg: GearRequest):
        self.pending.append((stamp_to_s(msg.header.stamp), int(msg.gear), msg.source))
        self.pending.sort(key=lambda p: p[0])
        self.publish_status()

    def on_reset(self, req, resp):
        ok, why = self.ctl.reset(self.last_t or 0.0)
        self.pending.clear()
        resp.success, resp.message = ok, why
        self.get_logger().warn(why)
        self.publish_status(force=True)
        return resp

    # ------------------------------------------------------------------ control period
    def try_step(self):
        if self.pos is None or self.cur is None or self.pos[1] != self.cur[1]:
            return
        if not self._plant_listens and not self.plant_listens():
            return
        t = self.pos[1]
        if self.last_t is not None and t <= self.last_t:
            return
        self.last_meas_wall = time.monotonic()
        while self.pending and self.pending[0][0] <= t + 1e-9:
            _, gear, source = self.pending.pop(0)
            ok, why = self.ctl.request(gear, t)
            log = self.get_logger().info if ok else self.get_logger().warn
            log(f"gear {gear} from {source or '?'}: {why}")
            self.ctl.message = why if not ok else self.ctl.message
        faults_before = self.ctl.supervisor.faults
        cmd = self.ctl.update(t, self.pos[0], self.pos[1], self.cur[0], self.cur[1])
        if self.ctl.supervisor.faults != faults_before:
            self.get_logger().error(f"t={t:.3f} s: {self.ctl.message}")
        self.last_t = t
        self.publish_command(t, float(cmd.voltage_v), bool(cmd.enable))
        self.publish_status()

    def plant_listens(self) -> bool:
        """Whether the node that sends the measurements takes our commands yet. Until then the
        controller does not start (it stays in BOOT): a command sent before the plant's reader is
        matched is lost (volatile), and in real time the plant, getting none, keeps its bridge
        off while the supervisor takes the missing current for a lost supply."""
        if self.pub_cmd.get_subscription_count() == 0:
            return False
        senders = {(i.node_namespace, i.node_name) for i in self.get_publishers_info_by_topic("/parkact/position")}
        takers = {(i.node_namespace, i.node_name) for i in self.get_subscriptions_info_by_topic("/parkact/motor_command")}
        self._plant_listens = bool(senders & takers)
        if self._plant_listens:
            self.get_logger().info(f"the plant takes the commands: control starts at t={self.pos[1]:.3f} s")
        return self._plant_listens

    def publish_command(self, t_s: float, voltage_v: float, enable: bool):
        self.pub_cmd.publish(cdr.encode_motor_command(*s_to_sec_nanosec(t_s), voltage_v, enable))

    def on_status_timer(self):
        self.publish_status(force=True)

    def on_watchdog(self):
        # measurements stopped coming (plant gone, link down): latch the timeout, motor off.
        # Wall clock: in lockstep the sim time stops with the plant. Measurements already queued
        # count (after this process was not scheduled for a while, the timer may run first)
        if time.monotonic() - self.last_meas_wall > self.stale_wall_s:
            drain(self.drained_subscriptions)
        if time.monotonic() - self.last_meas_wall > self.stale_wall_s and self.last_t is not None:
            if not self.ctl.supervisor.faults & FaultBit.MEASUREMENT_TIMEOUT:
                self.ctl.trip(FaultBit.MEASUREMENT_TIMEOUT, f"no measurement for {self.stale_wall_s:.3f} s (wall)",
                              self.last_t)
                self.get_logger().error(self.ctl.message)
                self.publish_command(self.last_t, 0.0, False)
                self.publish_status(force=True)

    def publish_status(self, force=False):
        st = self.ctl.status
        key = (st.state, st.gear, st.target_gear, st.spring_loaded, int(st.faults), st.message, len(self.pending))
        if not force and key == self._last_status_key:
            return
        self._last_status_key = key
        msg = ActuatorStatus()
        s_to_stamp(self.last_t or 0.0, msg.header.stamp)
        msg.state = int(st.state)
        msg.gear = int(st.gear)
        msg.target_gear = int(st.target_gear)
        msg.spring_loaded = st.spring_loaded
        msg.faults = int(st.faults)
        msg.message = st.message
        msg.position = float(st.position_m) if st.position_m == st.position_m else 0.0
        msg.target_position = float(st.target_position_m)
        msg.voltage = float(st.voltage_v)
        msg.pending_requests = len(self.pending)
        self.pub_status.publish(msg)

    def publish_diagnostics(self):
        st = self.ctl.status
        self.pub_diag.publish(diagnostics(
            self, "parkact/controller", DiagnosticStatus.ERROR if st.faults else DiagnosticStatus.OK, st.message,
            (("state", st.state.name), ("gear", st.gear.name), ("faults", fault_names(st.faults)),
             ("i2t_a2s", f"{self.ctl.supervisor.i2t_a2s:.2f}"), ("time_s", self.last_t))))


def main(args=None) -> int:
    return run_node(ControllerNode, "controller", args)


if __name__ == "__main__":
    sys.exit(main())
