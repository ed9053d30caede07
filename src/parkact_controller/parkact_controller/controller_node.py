"""ROS 2 managed node wrapping the controller core: ``ros2 run parkact_controller controller``.

Lifecycle (``/controller/change_state``; ``node.autostart`` runs configure + activate itself):
configure validates the parameters and builds the core with its topics; activate starts
control; deactivate sends motor-off and stops; cleanup releases the core.

Event-driven like the rig's MCU on its ADC interrupt: once position and current of the same
stamp have arrived it runs one control period and publishes the motor command with that stamp
(in lockstep, the plant steps on it). Gear commands wait in the core's queue for their stamp
(0 = now), so scheduled scenario requests land on an exact period. A steady-clock timer
publishes the status at >= 20 Hz and watches for measurements that stop coming: on the wall
clock, with the lockstep or the real-time timeout as the measurements' stamps tell (a plant on
the wall clock stamps its samples near now; lockstep sim time starts at 0), whoever started it.
"""
from __future__ import annotations

import gc
import struct
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from parkact_msgs.msg import ActuatorStatus, Current, GearRequest, MotorCommand, SupplyVoltage
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from parkact_common.codes import FaultBit, State, fault_names
from parkact_common.config import config_path
from parkact_common.deadline import set_fifo_priority
from parkact_ros import wire
from parkact_ros.diagnostics import ERROR, OK, diagnostics
from parkact_ros.hot_path import HotPath, drain
from parkact_ros.managed_node import ManagedNode
from parkact_ros.node_main import run_node
from parkact_ros.parameters import TypedParameters
from parkact_ros.qos import (DIAGNOSTICS_QOS, REQUEST_QOS, STATUS_FOLLOW_QOS, loop_qos, s_to_sec_nanosec, s_to_stamp,
                             stamp_to_s)

from .actuator import ActuatorController
from .params import NODE_NAME, parse_controller_node_params, parse_controller_params

#: what ``ros2 param set`` may change while the controller runs (the core validates each set);
#: the period, the supply, the positions and the node's own settings need a restart
TUNABLE = ("gains.", "laws.", "braking_curve.", "profile.", "stop.", "pid.", "current_limit.", "spring_loading.",
           "supervisor.", "gear_hysteresis.", "load_profile")

#: measurement stamps within this of the wall clock: the plant runs on the wall clock
WALL_CLOCK_PLANT_S = 60.0

STEADY = rclpy.clock.ClockType.STEADY_TIME


def _parse(raw):
    return parse_controller_params(raw), parse_controller_node_params(raw)


class ControllerNode(ManagedNode):
    def __init__(self):
        super().__init__(NODE_NAME)
        self.parameters = TypedParameters(self, NODE_NAME, [config_path("controller.yaml")], _parse, TUNABLE,
                                          self._retune)
        # a parameter file no configure could accept fails the start at once (exit code 2),
        # whoever drives the transitions
        self.parameters.typed()
        self.autostart = bool(self.get_parameter("node.autostart").value)
        self.hot_path = HotPath(self, float(self.get_parameter("node.housekeeping_s").value))
        self.ctl: ActuatorController | None = None

    # ------------------------------------------------------------------ lifecycle
    def build(self):
        params, self.node_params = self.parameters.typed()
        self.ctl = ActuatorController(params)
        self.pos = self.cur = None          # (value, stamp)
        self.last_t = None
        self.last_meas_wall = time.monotonic()
        self.wall_clock_plant = None        # told by the first measurement
        self._steady_since = None
        self.stale_wall_s = self.node_params.measurement_stale_wall_s
        self.bad_measurements = 0
        self._last_status_key = None
        rel = self.node_params.loop_reliability
        self.pub_cmd = self.create_publisher(MotorCommand, "/parkact/motor_command", loop_qos(rel, writer=True))
        self.pub_status = self.create_publisher(ActuatorStatus, "/parkact/status", STATUS_FOLLOW_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        # the loop's messages go in and out serialized (parkact_ros.wire): rclpy's conversion to
        # and from Python objects was a fifth of a lockstep period
        self.hot_path.subscriptions = [
            self.create_subscription(JointState, "/parkact/position", self.on_position, loop_qos(rel, False), raw=True),
            self.create_subscription(Current, "/parkact/current", self.on_current, loop_qos(rel, False), raw=True),
            self.create_subscription(SupplyVoltage, "/parkact/supply", self.on_supply, loop_qos(rel, False), raw=True)]
        self.sub_supply = self.hot_path.subscriptions[-1]
        self.sup = None
        self.sub_gear = self.create_subscription(GearRequest, "/parkact/gear_command", self.on_gear, REQUEST_QOS)
        self.srv_reset = self.create_service(Trigger, "/parkact/controller/reset", self.on_reset)
        steady = rclpy.clock.Clock(clock_type=STEADY)
        self.timers_ = [self.create_timer(0.05, self.on_status_timer, clock=steady),
                        # a tenth of the real-time watchdog (50 ms); the executor runs every
                        # housekeeping_s beside the hot path anyway
                        self.create_timer(5e-3, self.on_watchdog, clock=steady),
                        self.create_timer(1.0, self.publish_diagnostics, clock=steady)]
        self.priority_note = set_fifo_priority(self.node_params.fifo_priority)
        self.get_logger().info(f"controller: period {params.control_period_s * 1e3:.2f} ms, "
                               f"load profile {params.load_profile}, {self.priority_note}")

    def start(self):
        # what exists now is never garbage: a full collection over it (rclpy, numpy, the
        # messages) paused the loop for tens of ms, past a wall-clock plant's 20 ms watchdog.
        # Done here, before the loop runs: run at the first measurement it took 274 ms on a
        # busy hour, and the samples' stamps then jumped past the 250 ms gap allowed
        gc.collect()
        gc.freeze()
        self.last_meas_wall = time.monotonic()
        self.publish_status(force=True)

    def stop(self):
        self.publish_command(self.last_t or 0.0, 0.0, False)

    def release(self):
        for sub in self.hot_path.subscriptions:
            self.destroy_subscription(sub)
        self.hot_path.subscriptions = []
        self.destroy_subscription(self.sub_gear)
        self.destroy_service(self.srv_reset)
        for t in self.timers_:
            self.destroy_timer(t)
        self.flush_writers((self.pub_cmd, self.pub_status), self.node_params.stop_flush_s)
        for pub in (self.pub_cmd, self.pub_status, self.pub_diag):
            self.destroy_publisher(pub)
        self.ctl = None

    def _retune(self, typed, names):
        if self.ctl is not None:
            self.ctl.retune(typed[0])
            self.get_logger().info(f"parameters set: {', '.join(names)}")

    # ------------------------------------------------------------------ inputs
    def on_position(self, data: bytes):
        try:
            t, x = wire.decode_joint_position(data)
        except (struct.error, ValueError):
            return self._bad_measurement("/parkact/position")
        if x is None:
            return None
        self.pos = (x, t)
        self.try_step()

    def on_current(self, data: bytes):
        try:
            t, i, watchdog_tripped = wire.decode_current(data)
        except (struct.error, ValueError):
            return self._bad_measurement("/parkact/current")
        self.cur = (i, t, watchdog_tripped)
        self.try_step()

    def on_supply(self, data: bytes):
        try:
            t, v = wire.decode_supply_voltage(data)
        except (struct.error, ValueError):
            return self._bad_measurement("/parkact/supply")
        self.sup = (v, t)
        self.try_step()

    def _bad_measurement(self, topic: str) -> None:
        # DDS checks the type, so only a damaged or truncated sample gets here: it is no
        # measurement, and the stale-measurement watchdog decides if they stop coming
        self.bad_measurements += 1
        if self.bad_measurements == 1 or self.bad_measurements % 1000 == 0:
            self.get_logger().error(f"{topic}: undecodable sample ({self.bad_measurements} so far): ignored")

    def on_gear(self, msg: GearRequest):
        self.ctl.schedule(int(msg.gear), stamp_to_s(msg.header.stamp), msg.source)
        self.publish_status()

    def on_reset(self, req, resp):
        ok, why = self.ctl.reset(self.last_t or 0.0)
        resp.success, resp.message = ok, why
        self.get_logger().warn(why)
        self.publish_status(force=True)
        return resp

    # ------------------------------------------------------------------ control period
    def _learn_timing(self, stamp_s: float) -> None:
        """Lockstep or wall clock, from the first measurement's stamp: the measurement watchdog
        and the scheduling follow the plant, whoever started the nodes."""
        self.wall_clock_plant = abs(time.time() - stamp_s) < WALL_CLOCK_PLANT_S
        n = self.node_params
        if self.wall_clock_plant:
            self.stale_wall_s = n.realtime_measurement_stale_wall_s
            self.ctl.supervisor.command_latency_s = n.realtime_command_latency_s
            # the plant keeps wall time: the controller must answer within its watchdog however
            # loaded the machine is
            self.priority_note = set_fifo_priority(n.realtime_fifo_priority)
        self.get_logger().info(f"plant on the {'wall clock' if self.wall_clock_plant else 'lockstep sim time'}: "
                               f"measurement watchdog {self.stale_wall_s:g} s (wall), commands reach it up to "
                               f"{self.ctl.supervisor.command_latency_s * 1e3:g} ms late, {self.priority_note}")

    def try_step(self):
        if not self.active or self.pos is None or self.cur is None or self.pos[1] != self.cur[1]:
            return
        # a plant that measures its supply sends it with each sample: the period waits for it (a
        # lockstep run stays exact); one that does not (a rig without it) is run without
        supply_v = None
        if self.sup is not None and self.sup[1] == self.pos[1]:
            supply_v = self.sup[0]
        elif self.sub_supply.get_publisher_count() > 0:
            return
        # control starts once the plant takes the commands: a command sent before the plant's
        # reader is matched is lost, and a real-time plant then keeps its bridge off while the
        # supervisor takes the missing current for a lost supply
        if self.last_t is None and self.pub_cmd.get_subscription_count() == 0:
            return
        t = self.pos[1]
        if self.last_t is not None and t <= self.last_t:
            return
        if self.wall_clock_plant is None:
            self._learn_timing(t)
        now = time.monotonic()
        if self.wall_clock_plant and self.ctl.state == State.BOOT:
            # spring loading waits for a steady stream (node.realtime_boot_settle_s without a gap
            # over node.realtime_boot_max_gap_s)
            if self._steady_since is None or now - self.last_meas_wall > self.node_params.realtime_boot_max_gap_s:
                self._steady_since = now
            self.ctl.hold_boot = now - self._steady_since < self.node_params.realtime_boot_settle_s
        self.last_meas_wall = now
        faults_before = self.ctl.supervisor.faults
        cmd = self.ctl.update(t, self.pos[0], self.pos[1], self.cur[0], self.cur[1], supply_v, self.cur[2])
        for ok, text in self.ctl.decisions:
            # (rclpy wants one severity per logging call site)
            if ok:
                self.get_logger().info(text)
            else:
                self.get_logger().warn(text)
        if self.ctl.supervisor.faults != faults_before:
            self.get_logger().error(f"t={t:.3f} s: {self.ctl.message}")
        self.last_t = t
        self.publish_command(t, float(cmd.voltage_v), bool(cmd.enable), bool(cmd.release_latch))
        self.publish_status()

    def publish_command(self, t_s: float, voltage_v: float, enable: bool, release_latch: bool | None = None):
        """``release_latch`` None: as the controller's last command (a latch let go stays let go)."""
        if release_latch is None:
            release_latch = bool(self.ctl is not None and self.ctl.command.release_latch)
        self.pub_cmd.publish(wire.encode_motor_command(*s_to_sec_nanosec(t_s), voltage_v, enable, release_latch))

    def on_status_timer(self):
        self.publish_status(force=True)

    def on_watchdog(self):
        # measurements stopped coming (plant gone, link down): latch the timeout, motor off.
        # Wall clock: in lockstep the sim time stops with the plant. Measurements already queued
        # count (after this process was not scheduled for a while, the timer may run first)
        if not self.active or self.last_t is None or time.monotonic() - self.last_meas_wall <= self.stale_wall_s:
            return
        drain(self.hot_path.subscriptions)
        if time.monotonic() - self.last_meas_wall > self.stale_wall_s:
            if not self.ctl.supervisor.faults & FaultBit.MEASUREMENT_TIMEOUT:
                self.ctl.trip(FaultBit.MEASUREMENT_TIMEOUT, f"no measurement for {self.stale_wall_s:.3f} s (wall)",
                              self.last_t)
                self.get_logger().error(self.ctl.message)
                self.publish_command(self.last_t, 0.0, False)
                self.publish_status(force=True)

    def publish_status(self, force=False):
        st = self.ctl.status
        n_pending = len(self.ctl.pending)
        key = (st.state, st.gear, st.target_gear, st.spring_loaded, int(st.faults), st.message, n_pending)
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
        msg.pending_requests = n_pending
        s_to_stamp(st.state_since_s, msg.state_since)
        self.pub_status.publish(msg)

    def publish_diagnostics(self):
        st = self.ctl.status
        self.pub_diag.publish(diagnostics(
            self, "parkact/controller", ERROR if st.faults else OK, st.message,
            (("state", st.state.name), ("gear", st.gear.name), ("faults", fault_names(st.faults)),
             ("active", self.active), ("i2t_a2s", f"{self.ctl.supervisor.i2t_a2s:.2f}"),
             ("winding_estimate_c", f"{self.ctl.supervisor.winding_c:.1f}"),
             # the armature as the controller has learnt it (the braking curve and the current limiter run on it)
             ("armature_resistance_ohm", f"{self.ctl.armature.resistance_ohm:.4f}"),
             ("armature_inductance_h", f"{self.ctl.armature.inductance_h:.3g}"),
             ("armature_back_emf_v_s_per_m", f"{self.ctl.armature.back_emf_v_s_per_m:.2f}"),
             ("armature_periods_learnt", self.ctl.armature.updates), ("time_s", self.last_t),
             ("plant_clock", {None: "unknown", True: "wall", False: "lockstep"}[self.wall_clock_plant]),
             ("bad_measurements", self.bad_measurements))))


def main(args=None) -> int:
    return run_node(ControllerNode, "controller", args)


if __name__ == "__main__":
    sys.exit(main())
