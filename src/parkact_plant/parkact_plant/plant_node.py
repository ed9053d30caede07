"""ROS 2 managed node wrapping the simulated plant: ``ros2 run parkact_plant plant``.

Lifecycle (``/plant/change_state``; ``node.autostart`` runs configure + activate itself):
configure validates the parameters and builds the plant core and its MCU behaviour
(:class:`~parkact_plant.driver.PlantDriver`), with its topics and services; activate starts
the loop; deactivate turns the bridge off and stops it; cleanup releases the core.

Timing (``node.timing``):

``lockstep`` (sim time)
    publishes ``/clock`` and the sensors for time t_k, waits for the controller's command
    stamped t_k, then advances one control period. Paced (``real_time_factor`` > 0, the
    default 1.0), each sample waits for its time on the wall clock
    (:class:`parkact_common.pacing.Pacer`): a process descheduled for a while slows the
    simulation and faults nothing, since every timeout runs on the samples' time. Without a
    command for ``lockstep_idle_s`` of wall time it advances anyway (a dead controller must
    not stop the world); the command watchdog then runs on plant time.
``realtime``
    ticks on absolute wall-clock deadlines in the spin loop (:class:`parkact_ros.hot_path.HotPath`),
    stepping with the newest command.
"""
from __future__ import annotations

import json
import struct
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from parkact_msgs.msg import Current, MotorCommand, PlantState, SupplyVoltage
from parkact_msgs.srv import InjectFault, SetSupply
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from parkact_common.config import config_path
from parkact_common.deadline import Deadlines, set_fifo_priority
from parkact_common.pacing import Pacer
from parkact_common.params_io import load_params
from parkact_ros import wire
from parkact_ros.diagnostics import OK, WARN, diagnostics
from parkact_ros.hot_path import HotPath
from parkact_ros.managed_node import ManagedNode
from parkact_ros.node_main import run_node
from parkact_ros.parameters import TypedParameters
from parkact_ros.qos import CLOCK_QOS, DIAGNOSTICS_QOS, PROGRESS_QOS, TRUTH_QOS, loop_qos, s_to_sec_nanosec

from .driver import PlantDriver
from .params import NODE_NAME, parse_plant_node_params, parse_plant_params
from .plant import Fault, Plant

#: what may change while the plant runs (``ros2 param set``); the physics needs a restart
TUNABLE = ("node.real_time_factor", "node.pacing_max_lag_s", "node.command_timeout_s", "node.watchdog_reaction", "node.watchdog_brake_s", "node.lockstep_idle_s",
           "node.diagnostics_period_s", "node.truth_every_n")

STEADY = rclpy.clock.ClockType.STEADY_TIME
#: the ground truth's joints on /parkact/joint_states (the motor, the two runners' ends)
JOINT_NAMES = (b"motor", b"drive_runner", b"cable")


def _parse(raw):
    return parse_plant_params(raw), parse_plant_node_params(raw, float(raw["control_period_s"]))


class PlantNode(ManagedNode):
    def __init__(self):
        super().__init__(NODE_NAME)
        extra = {}
        if "control_period_s" not in load_params([config_path("plant.yaml")], NODE_NAME):
            # the plant steps once per control period: the controller's, from its file
            extra["control_period_s"] = load_params([config_path("controller.yaml")], "controller")["control_period_s"]
        self.parameters = TypedParameters(self, NODE_NAME, [config_path("plant.yaml")], _parse, TUNABLE,
                                          self._retune, extra)
        # a parameter file no configure could accept fails the start at once (exit code 2),
        # whoever drives the transitions
        self.parameters.typed()
        self.autostart = bool(self.get_parameter("node.autostart").value)
        self.hot_path = HotPath(self, float(self.get_parameter("node.housekeeping_s").value))
        self.driver: PlantDriver | None = None
        self.steps = 0
        self._work_s = self._wait_s = 0.0
        self.timing = "?"

    # ------------------------------------------------------------------ lifecycle
    def build(self):
        self.params, self.node_params = self.parameters.typed()
        n = self.node_params
        self.timing, self.period_s = n.timing, n.control_period_s
        self.driver = PlantDriver(Plant(self.params), n.watchdog)
        self.pacer = Pacer(n.real_time_factor if self.timing == "lockstep" else 0.0, n.pacing_max_lag_s)
        # compile the kernel now (numba, ~0.2 s), on a throwaway copy: not in the first period
        Plant(self.params).step(self.period_s, 0.0, False)
        self.steps = self.stale_commands = self.gap_periods = 0
        self._bad_kind, self._bad_logged = "", 0.0
        self._t_published = None                      # where a lockstep period's wall time goes
        self._sample_ns = 0                           # real time: the stamp of the sample being taken
        self._wait_s = self._work_s = 0.0
        self._last_out = self.driver.plant.read()
        writer_qos = loop_qos(n.loop_reliability, writer=True)
        self.pub_pos = self.create_publisher(JointState, "/parkact/position", writer_qos)
        self.pub_cur = self.create_publisher(Current, "/parkact/current", writer_qos)
        self.pub_sup = self.create_publisher(SupplyVoltage, "/parkact/supply", writer_qos)
        self.pub_js = self.create_publisher(JointState, "/parkact/joint_states", TRUTH_QOS)
        self.pub_state = self.create_publisher(PlantState, "/parkact/plant/state", TRUTH_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        self.pub_clock = self.create_publisher(Clock, "/clock", CLOCK_QOS) if self.timing == "lockstep" else None
        # the loop's messages go in and out serialized (parkact_ros.wire): rclpy's conversion to
        # and from Python objects was a fifth of a lockstep period
        self.sub_cmd = self.create_subscription(MotorCommand, "/parkact/motor_command", self.on_command,
                                                loop_qos(n.loop_reliability, writer=False), raw=True)
        self.srv_fault = self.create_service(InjectFault, "/parkact/plant/inject_fault", self.on_inject)
        self.srv_supply = self.create_service(SetSupply, "/parkact/plant/set_supply", self.on_set_supply)
        self.diag_timer = self.create_timer(n.diagnostics_period_s, self.publish_diagnostics,
                                            clock=rclpy.clock.Clock(clock_type=STEADY))
        self.idle_timer = None
        # lockstep: a recorder's progress holds the simulation within node.recorder_lead_s of it
        self.sub_progress = (self.create_subscription(Clock, "/parkact/recorder/progress", self.on_recorder_progress,
                                                      PROGRESS_QOS, raw=True) if self.timing == "lockstep" else None)
        self._recorded_s: float | None = None         # the recorder's progress; None: none heard
        self._held_since = None
        self.recorder_holds = self.recorder_gave_up = 0
        self.hot_path.subscriptions = [self.sub_cmd] + ([self.sub_progress] if self.sub_progress else [])
        self.get_logger().info(
            f"plant: {self.timing}{self._pacing_note()}, loop QoS {n.loop_reliability}, period {self.period_s * 1e3:.2f} ms, {self.driver.plant.pwm_mode} PWM, "
            f"gearbox {self.params.gearbox.name}, spring {'loaded' if self.params.initial_spring_loaded else 'relaxed'}")

    def _pacing_note(self) -> str:
        if self.timing != "lockstep":
            return ""
        return f" paced at {self.pacer.real_time_factor:g}x real time" if self.pacer.paced else " unpaced"

    def start(self):
        n = self.node_params
        if self.timing == "lockstep":
            self._started = False
            self.waiting_since = time.monotonic()
            self.idle_timer = self.create_timer(n.lockstep_idle_s / 5, self.lockstep_idle_check,
                                                clock=rclpy.clock.Clock(clock_type=STEADY))
        else:
            self._sample_ns = 0                       # the time inactive is no gap to integrate
            self._stats_from_step = self.steps + int(round(n.realtime_stats_after_s / self.period_s))
            self.priority_note = set_fifo_priority(n.realtime_fifo_priority)
            # under SCHED_FIFO the loop polls between ticks and blocks this long once a period;
            # under the normal scheduler it blocks (parkact_ros.hot_path)
            self.hot_path.set_rest(n.realtime_rest_s if self.priority_note.startswith("SCHED_FIFO") else None)
            self.hot_path.final_approach_s = n.realtime_final_approach_s
            # what exists now (numba, rclpy, the model) is never garbage: a full collection over
            # it pauses the loop for milliseconds
            import gc
            gc.collect()
            gc.freeze()
            # the clock starts once the plant's own reader has matched a command writer: a
            # controller starts driving at the first sample, and a command sent before this
            # reader knows its writer is lost (across hosts discovery takes 100s of ms; the
            # bridge then stayed off under a full-voltage command: a false supply loss)
            self.idle_timer = self.create_timer(0.01, self._start_when_commanded,
                                                clock=rclpy.clock.Clock(clock_type=STEADY))
        self.get_logger().info(f"active at t={self.driver.t_s:.3f} s")

    def _start_when_commanded(self):
        if self.sub_cmd.get_publisher_count() == 0 or self.hot_path.periodic is not None:
            return
        self.destroy_timer(self.idle_timer)
        self.idle_timer = None
        self.hot_path.periodic = (Deadlines(self.period_s), self.realtime_tick)
        self.get_logger().info("a command writer is matched: the real-time loop starts")

    def stop(self):
        if self.hot_path.periodic is not None:
            self._write_loop_figures()
        elif self.timing == "realtime":
            self.get_logger().info("real-time loop: never started (no command writer was matched)")
        self.hot_path.periodic = None
        if self.idle_timer is not None:
            self.destroy_timer(self.idle_timer)
            self.idle_timer = None
        self.driver.command(0.0, False)
        self.get_logger().info(f"inactive at t={self.driver.t_s:.3f} s: bridge off")

    def release(self):
        flow = (self.pub_pos, self.pub_cur, self.pub_sup, self.pub_js, self.pub_state, self.pub_clock)
        self.flush_writers(flow, self.node_params.stop_flush_s)
        for pub in flow + (self.pub_diag,):
            if pub is not None:
                self.destroy_publisher(pub)
        self.destroy_subscription(self.sub_cmd)
        if self.sub_progress is not None:
            self.destroy_subscription(self.sub_progress)
        self.destroy_service(self.srv_fault)
        self.destroy_service(self.srv_supply)
        self.destroy_timer(self.diag_timer)
        self.hot_path.subscriptions = []
        self.driver = None

    def _retune(self, typed, names):
        params, n = typed
        self.node_params = n
        if self.driver is None:
            return
        self.driver.watchdog = n.watchdog
        if {"node.real_time_factor", "node.pacing_max_lag_s"} & set(names) and self.timing == "lockstep":
            self.pacer.max_lag_s = n.pacing_max_lag_s
            self.pacer.set_factor(n.real_time_factor)
        if "node.diagnostics_period_s" in names:
            self.destroy_timer(self.diag_timer)
            self.diag_timer = self.create_timer(n.diagnostics_period_s, self.publish_diagnostics,
                                                clock=rclpy.clock.Clock(clock_type=STEADY))
        if "node.lockstep_idle_s" in names and self.idle_timer is not None:
            self.destroy_timer(self.idle_timer)
            self.idle_timer = self.create_timer(n.lockstep_idle_s / 5, self.lockstep_idle_check,
                                                clock=rclpy.clock.Clock(clock_type=STEADY))
        self.get_logger().info(f"parameters set: {', '.join(names)}")

    # ------------------------------------------------------------------ inputs
    def on_command(self, data: bytes):
        if not self.active:
            return
        try:
            stamp, v, enable, release = wire.decode_motor_command(data)
        except (struct.error, ValueError):
            stamp, v, enable, release = float("nan"), float("nan"), False, False   # refused below, bridge off
        d = self.driver
        if self.timing == "realtime" and stamp != 0.0:
            # a command answers the sample it is stamped with: one older than the watchdog (held
            # up by the network, resent by a reliable writer after a link came back) is history
            if self.get_clock().now().nanoseconds * 1e-9 - stamp > d.watchdog.command_timeout_s:
                self.stale_commands += 1
                return
        if self.timing == "lockstep" and not abs(stamp - d.t_s) < 0.5 * self.period_s:     # (a NaN never is)
            return                                      # not the answer to this period's sample
        if release and not d.release_latch:
            self.get_logger().warn(f"t={d.t_s:.3f} s: the controller releases the latch: the spring returns the cable to P")
        error = d.command(v, enable, release)
        if error:
            # every new kind of bad command is logged, a repeated one once a second
            kind = error.split(" V ")[-1] if " V " in error else error
            now = time.monotonic()
            if kind != self._bad_kind or now - self._bad_logged > 1.0:
                self._bad_kind, self._bad_logged = kind, now
                self.get_logger().error(f"{error}: bridge off")
        if self.timing == "lockstep":
            if self._recorder_ahead_ok():
                self.advance()
            else:
                self._held_since = time.monotonic()
                self.recorder_holds += 1

    def _recorder_ahead_ok(self) -> bool:
        """Lockstep: may the plant step past the recorder's progress? (a recorder it has never
        heard from holds nothing)"""
        return (self._recorded_s is None
                or self.driver.t_s - self._recorded_s < self.node_params.recorder_lead_s - 1e-9)

    def on_recorder_progress(self, data: bytes):
        try:
            self._recorded_s = wire.header_stamp_s(data)
        except (struct.error, IndexError):
            return
        if self._held_since is not None and self._recorder_ahead_ok():
            self._held_since = None
            self.advance()

    def on_inject(self, req: InjectFault.Request, resp: InjectFault.Response):
        try:
            resp.message = self.driver.schedule_fault(req.at_time_s, req.fault)
        except ValueError:
            resp.success = False
            resp.message = (f"unknown fault code {req.fault}; known: "
                            + ", ".join(f"{f.value}={f.name}" for f in Fault))
            return resp
        if not req.at_time_s > self.driver.t_s:
            self.get_logger().warn(f"fault injected: {resp.message}")
        resp.success = True
        return resp

    def on_set_supply(self, req: SetSupply.Request, resp: SetSupply.Response):
        try:
            resp.message = self.driver.schedule_supply(req.at_time_s, req.voltage_v, req.ramp_s)
        except ValueError as exc:
            resp.success = False
            resp.message = f"refused: {exc}"
            self.get_logger().warn(f"set_supply {resp.message}")
            return resp
        if not req.at_time_s > self.driver.t_s:
            self.get_logger().warn(f"supply set: {resp.message}")
        resp.success = True
        return resp

    # ------------------------------------------------------------------ stepping
    def advance(self):
        t_in = time.perf_counter()
        if self._t_published is not None:
            self._wait_s += t_in - self._t_published      # sensors out -> command back
        out, events = self.driver.advance(self.period_s)
        self._log_driver_events(events)
        self.steps += 1
        self._last_out = out
        slept_s = self.pacer.wait(self.driver.t_s)
        self.publish(out)
        self._t_published = time.perf_counter()
        self._work_s += self._t_published - t_in - slept_s
        self.waiting_since = time.monotonic()

    def _log_driver_events(self, events):
        for ev in events:
            # (rclpy wants one severity per logging call site)
            if ev.kind == "commands":
                self.get_logger().info(ev.text)
            else:
                self.get_logger().warn(ev.text)

    def realtime_tick(self, lateness_s: float = 0.0):
        # the samples are stamped with their deadline, the instant they describe: a tick that
        # runs late (caught up back to back) must not look like a runner moving faster
        sample_ns = self.get_clock().now().nanoseconds - int(lateness_s * 1e9)
        # periods the loop gave up (a stall longer than it catches up) still passed for the
        # actuator: integrated with the command held (PlantDriver.catch_up; the watchdog sees the gap)
        if self._sample_ns:
            gap = int(round((sample_ns - self._sample_ns) / (self.period_s * 1e9))) - 1
            if gap > 0:
                self._log_driver_events(self.driver.catch_up(gap, self.period_s))
                self.gap_periods += gap
        self._sample_ns = sample_ns
        self.advance()
        if self.steps == self._stats_from_step:
            self.hot_path.periodic[0].reset_stats()

    def lockstep_idle_check(self):
        if not self._started:
            # the first sample goes out once the controller listens to the sensors and talks to us
            if self.pub_pos.get_subscription_count() > 0 and self.sub_cmd.get_publisher_count() > 0:
                self._started = True
                self.pacer.set_factor(self.pacer.real_time_factor)      # the schedule starts here
                self.pacer.wait(self.driver.t_s)
                self.publish(self._last_out)
            return
        if self._held_since is not None:
            if time.monotonic() - self._held_since > self.node_params.recorder_give_up_s:
                # a recorder that went silent (stopped, killed) holds the world no longer
                self.recorder_gave_up += 1
                self._held_since = None
                self.get_logger().warn(f"the recorder's progress stopped at t={self._recorded_s:.3f} s: "
                                       "the simulation goes on without waiting for it")
                self._recorded_s = None                # (holds nothing until it is heard again)
                self.advance()
            return
        if time.monotonic() - self.waiting_since > self.node_params.lockstep_idle_s:
            if self.driver.last_command_t_s is None:
                # no command yet: the controller may still be discovering us; send the same
                # sample again (a new read would draw new sensor noise: runs would differ)
                self.publish(self._last_out)
                self.waiting_since = time.monotonic()
            else:
                self.advance()                        # the controller went away: the world goes on

    # ------------------------------------------------------------------ outputs
    def publish(self, out):
        tr = out.truth
        sec, nanosec = (s_to_sec_nanosec(self.driver.t_s) if self.pub_clock is not None
                        else divmod(self._sample_ns, 1_000_000_000))
        # the controller's inputs first: they are the lockstep loop's critical path; what
        # nobody listens to is not built (a publish costs tens of us even with no reader)
        self.pub_sup.publish(wire.encode_supply_voltage(sec, nanosec, out.supply_v))
        self.pub_cur.publish(wire.encode_current(sec, nanosec, out.current_a, self.driver.watchdog_holds))
        self.pub_pos.publish(wire.encode_joint_position(sec, nanosec, b"drive_runner", out.position_m))
        if self.pub_clock is not None and self.pub_clock.get_subscription_count():
            self.pub_clock.publish(wire.encode_clock(sec, nanosec))
        if self.steps % self.node_params.truth_every_n:
            return
        if self.pub_js.get_subscription_count():
            self.pub_js.publish(wire.encode_joint_states(
                sec, nanosec, JOINT_NAMES, (tr.motor_angle_rad, tr.drive_runner_position_m, tr.cable_position_m),
                (tr.motor_speed_rad_s, tr.motor_speed_rad_s * self.params.transmission.ratio_m_per_rad,
                 tr.cable_speed_m_s)))
        if self.pub_state.get_subscription_count():
            self.pub_state.publish(wire.encode_plant_state(
                sec, nanosec, tr.cable_position_m, tr.drive_runner_position_m, tr.motor_speed_rad_s,
                tr.motor_current_a, tr.motor_voltage_v, tr.supply_voltage_v, tr.spring_force_n, tr.gearbox_force_n,
                tr.latched, tr.magnet_powered, tr.bridge_enabled, tr.cable_speed_m_s, tr.faults,
                self.driver.command_age_s))

    def period_budget(self) -> dict[str, float]:
        """Mean wall time per step, us: the plant's own (step + publish) and, in lockstep, the
        wait from its sensors going out to the command coming back (DDS both ways + the controller)."""
        n = max(self.steps, 1)
        out = {"step_and_publish_us": self._work_s / n * 1e6}
        if self.timing == "lockstep":
            out["wait_for_command_us"] = self._wait_s / n * 1e6
        return out

    def _write_loop_figures(self):
        """The real-time loop's figures after its warm-up: logged, and written as JSON to
        ``node.loop_figures_file`` where one is named (a benchmark reads them there)."""
        deadlines = self.hot_path.periodic[0]
        self.get_logger().info(f"real-time loop ({self.priority_note}), after the first "
                               f"{self.node_params.realtime_stats_after_s:g} s: {deadlines.summary()}")
        if self.node_params.loop_figures_file:
            with open(self.node_params.loop_figures_file, "w") as f:
                # (gap_periods: over the whole run, warm-up included: the periods no sample went out for;
                # last_sample_s: the stamp of the last sample sent, the end a recording of it reaches)
                json.dump(deadlines.figures() | {"priority": self.priority_note, "gap_periods": self.gap_periods,
                                                 "samples": self.steps, "last_sample_s": self._sample_ns * 1e-9}, f)

    def close(self):
        if self.steps:
            self.get_logger().info(f"{self.steps} steps; per step: "
                                   + ", ".join(f"{k} {v:.0f}" for k, v in self.period_budget().items()))
            if self.pacer.paced:
                f = self.pacer.figures()
                self.get_logger().info(f"paced at {f['real_time_factor']:g}x: achieved "
                                       f"{f['achieved_real_time_factor']:.4f}x, {f['pacing_slips']} slips "
                                       f"({f['pacing_slipped_s']:.3f} s behind)")

    def publish_diagnostics(self):
        d = self.driver
        tr = d.plant.truth
        self.pub_diag.publish(diagnostics(
            self, "parkact/plant", WARN if tr.faults or d.bad_commands else OK,
            "faults injected" if tr.faults else ("active" if self.active else "inactive"),
            (("timing", self.timing), ("active", self.active), ("time_s", f"{d.t_s:.3f}"), ("steps", self.steps),
             ("bridge_enabled", tr.bridge_enabled), ("bridge_input", d.bridge_input()[2]), ("latched", tr.latched),
             ("faults", tr.faults), ("bad_commands", d.bad_commands), ("stale_commands", self.stale_commands),
             ("watchdog_trips", d.watchdog_trips),
             ("gap_periods_integrated", self.gap_periods),
             ("recorder_holds", self.recorder_holds), ("recorder_waits_given_up", self.recorder_gave_up),
             *((k, f"{v:.4g}" if isinstance(v, float) else v) for k, v in self.pacer.figures().items()
               if self.timing == "lockstep"),
             ("command_age_s", f"{d.command_age_s:.4f}"),
             *((k, f"{v:.0f}") for k, v in self.period_budget().items())),
            hardware_id="simulated park actuator"))


def main(args=None) -> int:
    return run_node(PlantNode, "plant", args)


if __name__ == "__main__":
    sys.exit(main())
