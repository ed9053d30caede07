"""ROS 2 node wrapping the plant core: ``ros2 run parkact_plant plant``.

Timing (``node.timing``):

``lockstep`` (sim time)
    publishes ``/clock`` and the sensors for time t_k, waits for the controller's command
    stamped t_k, then advances one control period. The closed loop is deterministic and runs
    as fast as the DDS round trip allows. Without a command for ``lockstep_idle_s`` of wall
    time it advances anyway with the last command (a dead controller must not stop the world),
    and once commands are older than ``command_timeout_s`` of plant time the bridge is off.
``realtime``
    a wall-clock timer at the control period steps the plant with the newest command.
"""
from __future__ import annotations

import struct
import sys
import time

import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from parkact_msgs.msg import Current, MotorCommand, PlantState
from parkact_msgs.srv import InjectFault
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger
from sensor_msgs.msg import JointState

from parkact_common import ros_cdr as cdr
from parkact_common.config import config_path
from parkact_common.deadline import Deadlines, set_fifo_priority
from parkact_common.params_io import ParameterError, load_params
from parkact_common.ros import (CLOCK_QOS, CONTROL_PUB_QOS, CONTROL_QOS, TRUTH_QOS, declare_nested, diagnostics, read_nested,
                                run_node, s_to_sec_nanosec)

from .params import NODE_NAME, parse_plant_params
from .plant import Fault, Plant, command_error


class PlantNode(Node):
    def __init__(self):
        super().__init__(NODE_NAME, automatically_declare_parameters_from_overrides=False)
        defaults = load_params([config_path("plant.yaml")], NODE_NAME)
        declare_nested(self, defaults)
        if not self.has_parameter("control_period_s"):
            ctl = load_params([config_path("controller.yaml")], "controller")
            self.declare_parameter("control_period_s", ctl["control_period_s"])
        names = [n for n in self._parameters if n not in ("use_sim_time", "control_period_s")]
        raw = read_nested(self, names)
        self.params = parse_plant_params(raw)         # ParameterError names the bad one
        node = raw["node"]
        self.timing = node["timing"]
        if self.timing not in ("lockstep", "realtime"):
            raise ParameterError(f"parameter 'node.timing' = {self.timing!r} is not lockstep or realtime")
        self.period_s = float(self.get_parameter("control_period_s").value)
        if not 0.0 < self.period_s <= 0.1:
            raise ParameterError(f"parameter 'control_period_s' = {self.period_s} outside (0, 0.1] s")
        self.command_timeout_s = float(node["command_timeout_s"])
        self.watchdog_reaction = node["watchdog_reaction"]
        if self.watchdog_reaction not in ("open", "brake"):
            raise ParameterError(f"parameter 'node.watchdog_reaction' = {self.watchdog_reaction!r} is not open or brake")
        self.watchdog_brake_s = float(node["watchdog_brake_s"])
        if not 0.0 <= self.watchdog_brake_s <= 10.0:
            raise ParameterError(f"parameter 'node.watchdog_brake_s' = {self.watchdog_brake_s} outside [0, 10] s")
        self.idle_s = float(node["lockstep_idle_s"])
        # the executor (services, timers, the other subscriptions) runs this often beside the hot path
        self.housekeeping_s = float(node["housekeeping_s"])
        if not 1e-4 <= self.housekeeping_s <= 0.05:
            raise ParameterError(f"parameter 'node.housekeeping_s' = {self.housekeeping_s} outside [1e-4, 0.05] s")
        self.wait_for_start = bool(node["wait_for_start"])
        self._start_requested = False
        self.truth_every_n = int(node["truth_every_n"])
        if self.truth_every_n < 1:
            raise ParameterError("parameter 'node.truth_every_n' must be >= 1")

        self.plant = Plant(self.params)
        # compile the kernel now (numba, ~0.2 s), on a throwaway copy: not in the first period
        Plant(self.params).step(self.period_s, 0.0, False)
        self.t_s = 0.0
        self.voltage_v = 0.0
        self.enable = False
        self.last_cmd_t_s = -1e9                      # plant time of the last command
        self.waiting_since = time.monotonic()
        self.pending_faults: list[tuple[float, int]] = []
        self.steps = 0
        self.bad_commands = 0
        self.stale_commands = 0                       # real time: older than the watchdog, ignored
        self._bad_kind, self._bad_logged = "", 0.0
        self._fresh = True
        self._t_published = None                      # where a lockstep period's wall time goes
        self._sample_ns = 0                           # real time: the stamp of the sample being taken
        self._wait_s = self._work_s = 0.0

        self.pub_pos = self.create_publisher(JointState, "/parkact/position", CONTROL_PUB_QOS)
        self.pub_cur = self.create_publisher(Current, "/parkact/current", CONTROL_PUB_QOS)
        self.pub_js = self.create_publisher(JointState, "/parkact/joint_states", TRUTH_QOS)
        self.pub_state = self.create_publisher(PlantState, "/parkact/plant/state", TRUTH_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # the loop's messages go in and out serialized (parkact_common.ros_cdr): rclpy's conversion
        # to and from Python objects was a fifth of a lockstep period
        self.drained_subscriptions = [
            self.create_subscription(MotorCommand, "/parkact/motor_command", self.on_command, CONTROL_QOS, raw=True)]
        self._sensor_name = b"drive_runner"
        self.create_service(InjectFault, "/parkact/plant/inject_fault", self.on_inject)
        self.create_service(Trigger, "/parkact/plant/start", self.on_start)
        self.create_timer(float(node["diagnostics_period_s"]), self.publish_diagnostics,
                          clock=rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME))
        if self.timing == "lockstep":
            self.pub_clock = self.create_publisher(Clock, "/clock", CLOCK_QOS)
            self.create_timer(self.idle_s / 5, self.lockstep_idle_check,
                              clock=rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME))
            self._started = False
        else:
            self.pub_clock = None
            # ticks on absolute deadlines in the spin loop (parkact_common.ros.HotPath), under
            # SCHED_FIFO where permitted: an rclpy timer drops late ticks
            self.periodic = (Deadlines(self.period_s), self.realtime_tick)
            self._stats_warmup_s = float(node["realtime_stats_after_s"])
            self._stats_from_step = int(round(self._stats_warmup_s / self.period_s))
            self.priority_note = set_fifo_priority(int(node["realtime_fifo_priority"]))
            # under SCHED_FIFO the loop polls between ticks, blocking this long once a period
            # (parkact_common.ros.HotPath._periodic); under the normal scheduler it blocks
            self.realtime_rest_s = float(node["realtime_rest_s"])
            if not 1e-5 <= self.realtime_rest_s <= 0.5 * self.period_s:
                raise ParameterError(f"parameter 'node.realtime_rest_s' = {self.realtime_rest_s} outside "
                                     f"[1e-5, {0.5 * self.period_s:g}] s (half the control period)")
            if not self.priority_note.startswith("SCHED_FIFO"):
                self.realtime_rest_s = None
            # what exists now (numba, rclpy, the model) is never garbage: a full collection
            # over it pauses the loop for milliseconds
            import gc
            gc.collect()
            gc.freeze()
        self.get_logger().info(
            f"plant: {self.timing}, period {self.period_s * 1e3:.2f} ms, {self.plant.pwm_mode} PWM, "
            f"gearbox {self.params.gearbox.name}, spring {'loaded' if self.params.initial_spring_loaded else 'relaxed'}")

    # ------------------------------------------------------------------ inputs
    def on_command(self, data: bytes):
        try:
            stamp, v, enable = cdr.decode_motor_command(data)
        except (struct.error, ValueError):
            stamp, v, enable = float("nan"), float("nan"), False       # refused below, bridge off
        if self.timing == "realtime" and stamp != 0.0:
            # a command answers the sample it is stamped with: one older than the watchdog (held
            # up by the network, resent by a reliable writer after a link came back) is history
            age = self.get_clock().now().nanoseconds * 1e-9 - stamp
            if age > self.command_timeout_s:
                self.stale_commands += 1
                return
        error = command_error(v, enable, self.params.bridge.supply_voltage_v)
        if error:
            self.bad_commands += 1
            # every new kind of bad command is logged, a repeated one once a second
            kind = error.split(" V ")[-1] if " V " in error else error
            now = time.monotonic()
            if kind != self._bad_kind or now - self._bad_logged > 1.0:
                self._bad_kind, self._bad_logged = kind, now
                self.get_logger().error(f"{error}: bridge off")
            v, enable = 0.0, False
        self.voltage_v, self.enable = v, enable
        if self.timing == "lockstep":
            if abs(stamp - self.t_s) < 0.5 * self.period_s:     # (a NaN stamp never is)
                self.last_cmd_t_s = self.t_s
                self.advance()
        else:
            self.last_cmd_t_s = self.t_s

    def on_start(self, req, resp):
        """Let a waiting lockstep run begin (``node.wait_for_start``): a scenario runner calls it
        once every scheduled event is in place."""
        self._start_requested = True
        resp.success = self.timing == "lockstep"
        resp.message = "starting" if resp.success else "real-time plant: already running"
        return resp

    def on_inject(self, req: InjectFault.Request, resp: InjectFault.Response):
        try:
            Fault(req.fault)
        except ValueError:
            resp.success = False
            resp.message = (f"unknown fault code {req.fault}; known: "
                            + ", ".join(f"{f.value}={f.name}" for f in Fault))
            return resp
        if req.at_time_s > self.t_s:
            # a request asked again (its answer was lost on the way) is scheduled once
            if (req.at_time_s, req.fault) not in self.pending_faults:
                self.pending_faults.append((req.at_time_s, req.fault))
                self.pending_faults.sort()
            resp.message = f"{Fault(req.fault).name.lower()} scheduled at t={req.at_time_s:.4f} s"
        else:
            resp.message = self.plant.inject(req.fault)
            self.get_logger().warn(f"fault injected: {resp.message}")
        resp.success = True
        return resp

    # ------------------------------------------------------------------ stepping
    def advance(self):
        t_in = time.perf_counter()
        if self._t_published is not None:
            self._wait_s += t_in - self._t_published      # sensors out -> command back
        while self.pending_faults and self.pending_faults[0][0] <= self.t_s + 1e-9:
            _, f = self.pending_faults.pop(0)
            self.get_logger().warn(f"fault injected: {self.plant.inject(f)}")
        fresh = self.t_s - self.last_cmd_t_s <= self.command_timeout_s + 1e-9
        if fresh != self._fresh and self.last_cmd_t_s > -1e8:
            self._fresh = fresh
            if fresh:
                self.get_logger().info(f"commands again at t={self.t_s:.3f} s: the bridge follows them")
            else:
                self.get_logger().warn(f"command watchdog: no command for {self.command_timeout_s * 1e3:.0f} ms "
                                       f"at t={self.t_s:.3f} s: bridge {self.watchdog_reaction}")
        if fresh:
            out = self.plant.step(self.period_s, self.voltage_v, self.enable)
        elif (self.watchdog_reaction == "brake"
              and self.t_s - self.last_cmd_t_s - self.command_timeout_s < self.watchdog_brake_s - 1e-9):
            out = self.plant.step(self.period_s, 0.0, True)
        else:
            out = self.plant.step(self.period_s, 0.0, False)
        self.t_s = round(self.t_s + self.period_s, 9)
        self.steps += 1
        self._last_out = out
        self.publish(out)
        self._t_published = time.perf_counter()
        self._work_s += self._t_published - t_in
        self.waiting_since = time.monotonic()

    def realtime_tick(self, lateness_s: float = 0.0):
        # the samples are stamped with their deadline, the instant they describe: a tick that
        # runs late (caught up back to back) must not look like a runner moving faster
        self._sample_ns = self.get_clock().now().nanoseconds - int(lateness_s * 1e9)
        self.advance()
        if self.steps == self._stats_from_step:
            self.periodic[0].reset_stats()

    def lockstep_idle_check(self):
        if not self._started:
            # start once the controller listens to the sensors and talks to us
            ready = self.pub_pos.get_subscription_count() > 0 and self.count_publishers("/parkact/motor_command") > 0
            if self.wait_for_start:
                ready = ready and self._start_requested
            if ready:
                self._started = True
                self._last_out = self.plant.read()
                self.publish(self._last_out)
            return
        if time.monotonic() - self.waiting_since > self.idle_s:
            if self.last_cmd_t_s < 0.0:
                # no command yet: the controller may still be discovering us; send the same
                # sample again (a new read would draw new sensor noise: runs would differ)
                self.publish(self._last_out)
                self.waiting_since = time.monotonic()
            else:
                self.advance()                        # the controller went away: the world goes on

    # ------------------------------------------------------------------ outputs
    def publish(self, out):
        tr = out.truth
        sec, nanosec = (s_to_sec_nanosec(self.t_s) if self.pub_clock is not None
                        else divmod(self._sample_ns, 1_000_000_000))
        # the controller's inputs first: they are the lockstep loop's critical path; what
        # nobody listens to is not built (a publish costs tens of us even with no reader)
        self.pub_cur.publish(cdr.encode_current(sec, nanosec, out.current_a))
        self.pub_pos.publish(cdr.encode_joint_position(sec, nanosec, self._sensor_name, out.position_m))
        stamp_src = TimeMsg(sec=sec, nanosec=nanosec)
        if self.pub_clock is not None and self.pub_clock.get_subscription_count():
            self.pub_clock.publish(Clock(clock=stamp_src))
        if self.steps % self.truth_every_n:
            return
        if self.pub_js.get_subscription_count():
            self._publish_joint_states(tr, stamp_src)
        if self.pub_state.get_subscription_count():
            self._publish_state(tr, stamp_src)

    def _publish_joint_states(self, tr, stamp_src):
        js = JointState()
        js.header.stamp = stamp_src
        js.name = ["motor", "drive_runner", "cable"]
        js.position = [tr.motor_angle_rad, tr.drive_runner_position_m, tr.cable_position_m]
        js.velocity = [tr.motor_speed_rad_s, tr.motor_speed_rad_s * self.params.transmission.ratio_m_per_rad,
                       tr.cable_speed_m_s]
        self.pub_js.publish(js)

    def _publish_state(self, tr, stamp_src):
        st = PlantState()
        st.header.stamp = stamp_src
        st.cable_position = tr.cable_position_m
        st.drive_runner_position = tr.drive_runner_position_m
        st.motor_speed = tr.motor_speed_rad_s
        st.motor_current = tr.motor_current_a
        st.motor_voltage = tr.motor_voltage_v
        st.supply_voltage = tr.supply_voltage_v
        st.spring_force = tr.spring_force_n
        st.gearbox_force = tr.gearbox_force_n
        st.latched = tr.latched
        st.magnet_powered = tr.magnet_powered
        st.bridge_enabled = tr.bridge_enabled
        st.cable_speed = tr.cable_speed_m_s
        st.faults = tr.faults
        st.command_age = max(0.0, self.t_s - self.last_cmd_t_s) if self.last_cmd_t_s > -1e8 else float("inf")
        self.pub_state.publish(st)

    def period_budget(self) -> dict[str, str]:
        """Mean wall time per step: the plant's own (step + publish) and, in lockstep, the wait
        from its sensors going out to the command coming back (DDS both ways + the controller)."""
        n = max(self.steps, 1)
        out = {"step_and_publish_us": f"{self._work_s / n * 1e6:.0f}"}
        if self.timing == "lockstep":
            out["wait_for_command_us"] = f"{self._wait_s / n * 1e6:.0f}"
        return out

    def close(self):
        if self.timing == "realtime":
            self.get_logger().info(f"real-time loop ({self.priority_note}), after the first "
                                   f"{self._stats_warmup_s:g} s: {self.periodic[0].summary()}")
        if self.steps:
            self.get_logger().info(f"{self.steps} steps; per step: "
                                   + ", ".join(f"{k} {v}" for k, v in self.period_budget().items()))

    def publish_diagnostics(self):
        tr = self.plant.truth
        self.pub_diag.publish(diagnostics(
            self, "parkact/plant", DiagnosticStatus.WARN if tr.faults or self.bad_commands else DiagnosticStatus.OK,
            "faults injected" if tr.faults else "ok",
            (("timing", self.timing), ("time_s", f"{self.t_s:.3f}"), ("steps", self.steps),
             ("bridge_enabled", tr.bridge_enabled), ("latched", tr.latched), ("faults", tr.faults),
             ("bad_commands", self.bad_commands), ("stale_commands", self.stale_commands),
             *self.period_budget().items()),
            hardware_id="simulated park actuator"))


def main(args=None) -> int:
    return run_node(PlantNode, "plant", args)


if __name__ == "__main__":
    sys.exit(main())
