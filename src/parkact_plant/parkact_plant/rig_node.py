"""``ros2 run parkact_plant rig``: the real plant, through the rig's MCU on a serial port.

A managed node, as the simulated plant is. Configure opens the port, shakes hands (the protocol
version must match: a mismatch fails the transition naming both) and configures the MCU;
activate starts the loop; deactivate commands the motor off. Each SAMPLE from the MCU becomes
``/parkact/position``, ``/parkact/current`` and ``/parkact/supply`` (calibrated,
``config/rig.yaml``) stamped with its arrival on the wall clock; every ``state_every_n``-th,
and any that changes the bridge, the watchdog flag, the faults or the latch, also becomes
``/parkact/rig/state`` (the raw counts, the bridge, the link's health); each ``/parkact/motor_command`` becomes a
COMMAND (duty = voltage / the measured supply). A serial reader thread owns the port's input;
the executor's thread writes the commands. A port that fails (unplugged) is reopened every
``reconnect_period_s`` and the MCU reconfigured; an MCU that resets (a HELLO_ACK unasked) is
reported and reconfigured. Nothing pretends to be ground truth: a rig has none.
"""
from __future__ import annotations

import gc
import math
import struct
import sys
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from parkact_msgs.msg import Current, MotorCommand, RigState, SupplyVoltage
from sensor_msgs.msg import JointState

from parkact_common.config import config_path
from parkact_common.deadline import set_fifo_priority
from parkact_common.params_io import ParameterError, load_params
from parkact_ros import wire
from parkact_ros.diagnostics import ERROR, OK, WARN, diagnostics
from parkact_ros.hot_path import HotPath
from parkact_ros.managed_node import ManagedNode
from parkact_ros.node_main import run_node
from parkact_ros.parameters import TypedParameters
from parkact_ros.qos import DIAGNOSTICS_QOS, TRUTH_QOS, loop_qos

from . import rig_protocol as proto
from .rig_link import LinkStats, McuClock, RigError, RigLink, parse_rig_params

NODE_NAME = "rig"
STEADY = rclpy.clock.ClockType.STEADY_TIME
#: the supply below which no duty is computed (the bridge is kept off): below the BTS7960's
#: undervoltage shutdown nothing drives anyway, and a duty from a near-zero divisor is noise
MIN_SUPPLY_V = 1.0
#: s: the executor (services, the diagnostics timer) runs this often beside the commands
HOUSEKEEPING_S = 0.01


def _state_events(s: proto.Sample) -> tuple:
    """What of a sample goes out on /parkact/rig/state at once when it changes."""
    return s.bridge_state, s.watchdog_tripped, s.faults, s.latch_released


def _newest_sample(messages: list, i: int) -> proto.Sample:
    """The last sample of the session ``messages[i]`` belongs to in one read (an MCU's HELLO_ACK
    starts a new session)."""
    newest = messages[i]
    for msg in messages[i + 1:]:
        if isinstance(msg, proto.HelloAck):
            break
        if isinstance(msg, proto.Sample):
            newest = msg
    return newest


class RigNode(ManagedNode):
    def __init__(self):
        super().__init__(NODE_NAME)
        extra = {}
        if "control_period_s" not in load_params([config_path("rig.yaml")], NODE_NAME):
            extra["control_period_s"] = load_params([config_path("controller.yaml")], "controller")["control_period_s"]
        self.parameters = TypedParameters(self, NODE_NAME, [config_path("rig.yaml")], parse_rig_params, (), None,
                                          extra)
        self.p = self.parameters.typed()
        self.autostart = self.p.autostart
        self.hot_path = HotPath(self, HOUSEKEEPING_S)
        self.link: RigLink | None = None
        self.stats = LinkStats()
        self.clock = McuClock()
        self._lock = threading.Lock()          # the link's write side and its (re)configuration
        self._stop = threading.Event()
        self._thread = None
        self._last = None                      # (Sample, wall time) of the latest sample
        self._since_state = 0                  # samples since /parkact/rig/state went out
        self._state_events = None              # its bridge, watchdog, faults, latch then
        self._stamp_to_seq: dict[int, int] = {}
        self.link_up = False
        self.stale_commands = 0
        self.bad_commands = 0
        self.commands_sent = 0

    # ------------------------------------------------------------------ lifecycle
    def build(self):
        p = self.p = self.parameters.typed()
        self.link = RigLink(p.port, p.baud)
        try:
            self.link.open()
            hello = self.link.handshake(p.mcu_config, p.handshake_timeout_s)
        except RigError as exc:
            self.link.close()
            raise ParameterError(str(exc)) from None
        if hello.adc_bits != p.calibration.adc_bits:
            self.link.close()
            raise ParameterError(f"the MCU's ADC has {hello.adc_bits} bits, calibration.adc_bits says "
                                 f"{p.calibration.adc_bits}: recalibrate (parkact rig calibrate)")
        self.get_logger().info(f"rig on {p.port}: MCU board 0x{hello.board_id:08x}, firmware build "
                               f"{hello.firmware_build}, protocol v{hello.version}, {hello.adc_bits}-bit ADC; "
                               f"period {p.control_period_s * 1e3:g} ms, watchdog {p.watchdog_ms} ms, "
                               f"brake {p.brake_ms} ms")
        rel = "reliable"
        writer_qos = loop_qos(rel, writer=True)
        self.pub_pos = self.create_publisher(JointState, "/parkact/position", writer_qos)
        self.pub_cur = self.create_publisher(Current, "/parkact/current", writer_qos)
        self.pub_sup = self.create_publisher(SupplyVoltage, "/parkact/supply", writer_qos)
        self.pub_state = self.create_publisher(RigState, "/parkact/rig/state", TRUTH_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        self.sub_cmd = self.create_subscription(MotorCommand, "/parkact/motor_command", self.on_command,
                                                loop_qos(rel, writer=False), raw=True)
        # the commands are taken as they come, not through the executor's rebuilt wait set
        self.hot_path.subscriptions = [self.sub_cmd]
        self.diag_timer = self.create_timer(p.diagnostics_period_s, self.publish_diagnostics,
                                            clock=rclpy.clock.Clock(clock_type=STEADY))
        self.stats = LinkStats()
        self.clock.restart()
        self.link_up = True
        self._last_sample_wall = time.monotonic()

    def start(self):
        self._stop.clear()
        # what exists now is never garbage: a full collection over it pauses every thread for
        # tens of ms (the MCU's watchdog is 20). Before the reader starts: collected after it,
        # with the GIL held throughout, the first samples once waited 350 ms, and the controller
        # latched a measurement timeout ("measurements 352 ms apart") before spring loading
        gc.collect()
        gc.freeze()
        # the reader and the executor's thread (which writes the commands) share the GIL: hand it
        # over within 0.5 ms, not Python's default 5 (a command held back that long misses its tick)
        sys.setswitchinterval(5e-4)
        # the samples the MCU streamed since the handshake wait in the port (a pty holds ~2 s of
        # them): read now they came in one burst, their stamps mapped from a delay of seconds
        # that then slewed down at 30 % of real time, and the controller saw them 300 ms apart
        self.link.discard_input()
        self.clock.restart()
        self.stats.restart()
        self._thread = threading.Thread(target=self._reader, name="rig-reader", daemon=True)
        self._thread.start()
        # every thread of the process, not the reader alone: a reader under SCHED_FIFO waiting
        # for the GIL that a preempted normal-priority thread holds (the executor's, writing a
        # command) stalled both directions for 50 ms (the MCU's watchdog and the controller's
        # measurement timeout tripped together)
        self.get_logger().info(f"rig loop: {set_fifo_priority(self.p.realtime_fifo_priority)}")

    def stop(self):
        self._send_off()
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self._thread = None

    def release(self):
        flow = (self.pub_pos, self.pub_cur, self.pub_sup, self.pub_state)
        self.flush_writers(flow, self.p.stop_flush_s)
        for pub in flow + (self.pub_diag,):
            self.destroy_publisher(pub)
        self.hot_path.subscriptions = []
        self.destroy_subscription(self.sub_cmd)
        self.destroy_timer(self.diag_timer)
        if self.link is not None:
            self.link.close()

    # ------------------------------------------------------------------ commands
    def _send_off(self):
        with self._lock:
            if self.link is not None and self.link.is_open:
                try:
                    self.link.command(False, 0.0, 0)
                except RigError:
                    pass

    def on_command(self, data: bytes):
        if not self.active:
            return
        try:
            stamp_s, v, enable, release_latch = wire.decode_motor_command(data)
        except (struct.error, ValueError):
            stamp_s, v, enable, release_latch = float("nan"), float("nan"), False, False
        now = self.get_clock().now().nanoseconds * 1e-9
        if now - stamp_s > self.p.watchdog_ms * 1e-3:
            self.stale_commands += 1          # older than the MCU's watchdog: history, not a command
            return
        last = self._last
        supply = self.p.calibration.supply_v(last[0].supply_counts) if last else 0.0
        if not math.isfinite(v) or supply < MIN_SUPPLY_V:
            if not math.isfinite(v):
                self.bad_commands += 1
            enable, duty = False, 0.0
        else:
            duty = v / supply
        answers = self._stamp_to_seq.get(int(round(stamp_s * 1e9)), 0)
        with self._lock:
            if not self.link_up:
                return
            # the send time is taken before the write: taken after it, a thread descheduled between
            # the two (the reader holding the GIL) stamped the command late, and the sample that
            # applied it came out before it was sent (a round trip of -1.06 ms under load)
            self.stats.sent(self.link.next_command_seq, time.monotonic())
            try:
                self.link.command(bool(enable), duty, answers, bool(release_latch))
            except RigError as exc:
                self.get_logger().warn(str(exc))
                return
        self.commands_sent += 1

    # ------------------------------------------------------------------ samples
    def _reader(self):
        next_reconnect = 0.0
        while not self._stop.is_set():
            if not self.link_up:
                if time.monotonic() >= next_reconnect:
                    next_reconnect = time.monotonic() + self.p.reconnect_period_s
                    self._reconnect()
                else:
                    time.sleep(0.005)
                continue
            try:
                messages = self.link.read()
            except RigError as exc:
                self._link_lost(str(exc))
                continue
            now_wall = time.monotonic()
            for i, msg in enumerate(messages):
                if isinstance(msg, proto.Sample):
                    if not self.clock.started:
                        self.clock.start_from(_newest_sample(messages, i).mcu_time_us, now_wall)
                    self._on_sample(msg, now_wall)
                elif isinstance(msg, proto.HelloAck):
                    self._on_mcu_reset(msg)
                elif isinstance(msg, proto.Fault):
                    self.get_logger().warn(f"MCU fault: {proto.FAULT_CODES.get(msg.code, msg.code)} "
                                           f"(latched 0x{msg.faults:04x})")
            if now_wall - self._last_sample_wall > self.p.link_timeout_s and self.link_up:
                self.get_logger().error(f"no sample from the MCU for {self.p.link_timeout_s:g} s")
                self._publish_state(None, False)
                self._last_sample_wall = now_wall          # (reported once per timeout)

    def _on_sample(self, s: proto.Sample, now_wall: float):
        self._last_sample_wall = now_wall
        self._last = (s, now_wall)
        # stamped with the MCU's own time of the sample, mapped onto the monotonic clock (McuClock;
        # its arrival: when the read that brought it returned), then onto ROS time as it reads now
        sample_s = self.clock.stamp_s(s.mcu_time_us, now_wall)
        self.stats.sample(s, now_wall, sample_s)
        ns = self.get_clock().now().nanoseconds - int(round((time.monotonic() - sample_s) * 1e9))
        self._stamp_to_seq[ns] = s.seq
        if len(self._stamp_to_seq) > 64:
            for k in list(self._stamp_to_seq)[:32]:
                del self._stamp_to_seq[k]
        sec, nanosec = divmod(ns, 1_000_000_000)
        cal = self.p.calibration
        self.pub_sup.publish(wire.encode_supply_voltage(sec, nanosec, cal.supply_v(s.supply_counts)))
        self.pub_cur.publish(wire.encode_current(sec, nanosec, cal.current_a(s.current_counts), bool(s.watchdog_tripped)))
        self.pub_pos.publish(wire.encode_joint_position(sec, nanosec, b"drive_runner", cal.position_m(s.pot_counts)))
        self._since_state += 1
        if self._since_state >= self.p.state_every_n or _state_events(s) != self._state_events:
            self._publish_state(s, True, (sec, nanosec))

    def _publish_state(self, s, link_up: bool, stamp=None):
        # packed by parkact_ros.wire: a RigState object a sample held the GIL the command writer
        # waits for
        if stamp is None:
            stamp = divmod(self.get_clock().now().nanoseconds, 1_000_000_000)
        s = s or proto.Sample(0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        self._since_state = 0
        self._state_events = _state_events(s) if link_up else None
        reader = self.link.reader if self.link else None
        st = self.stats
        self.pub_state.publish(wire.encode_rig_state(
            *stamp, link_up, s.seq, s.mcu_time_us, s.pot_counts, s.current_counts, s.supply_counts, s.bridge_state,
            s.watchdog_tripped, s.faults, s.last_command_seq, s.duty_q15 / proto.Q15, st.last_round_trip_s,
            st.last_receipt_round_trip_s,
            reader.frames if reader else 0, reader.bad_frames if reader else 0, st.lost_frames, st.mcu_resets,
            st.watchdog_trips, s.latch_released))

    def _on_mcu_reset(self, hello: proto.HelloAck):
        self.stats.mcu_resets += 1
        self.get_logger().error(f"the MCU reset itself (an unasked HELLO_ACK, firmware build "
                                f"{hello.firmware_build}): reconfiguring it")
        with self._lock:
            try:
                self.link.send(proto.Hello(proto.PROTOCOL_VERSION))
                self.link.configure(self.p.mcu_config, self.p.handshake_timeout_s)
                self.stats.restart()
                self.clock.restart()
                self.get_logger().info("MCU reconfigured after its reset")
            except RigError as exc:
                self._link_lost(f"reconfiguring after the MCU's reset: {exc}", locked=True)

    def _link_lost(self, why: str, locked: bool = False):
        if self.link_up:
            self.get_logger().error(f"rig link lost: {why}; reopening {self.p.port} every "
                                    f"{self.p.reconnect_period_s:g} s")
            self._publish_state(None, False)
        self.link_up = False
        if locked:
            self.link.close()
        else:
            with self._lock:
                self.link.close()

    def _reconnect(self):
        with self._lock:
            try:
                self.link.open()
                self.link.handshake(self.p.mcu_config, self.p.handshake_timeout_s)
            except RigError as exc:
                self.link.close()
                self.get_logger().debug(f"reconnect: {exc}")
                return
            self.stats.restart()
            self.clock.restart()
            self.link_up = True
            self._last_sample_wall = time.monotonic()
        self.get_logger().info(f"rig link back on {self.p.port}: MCU reconfigured")

    def close(self):
        st = self.stats
        self.get_logger().info(
            f"rig link: {st.samples} samples, {self.link.reader.bad_frames if self.link else 0} CRC errors, "
            f"{st.lost_frames} lost, {st.mcu_resets} MCU resets, {st.watchdog_trips} watchdog trips, "
            f"{self.commands_sent} commands sent, {self.stale_commands} stale ones dropped; round trip "
            f"p50 {st.round_trip_percentile_s(50) * 1e3:.2f} ms, p99 {st.round_trip_percentile_s(99) * 1e3:.2f} ms "
            f"(to the samples' arrival: p99 {st.round_trip_percentile_s(99, receipt=True) * 1e3:.2f} ms)")

    # ------------------------------------------------------------------ diagnostics
    def publish_diagnostics(self):
        st = self.stats
        level = OK if self.link_up else ERROR
        last = self._last[0] if self._last else None
        if level == OK and last is not None and (last.watchdog_tripped or last.faults):
            level = WARN
        msg = "link up" if self.link_up else "link down"
        period = max(self.p.diagnostics_period_s, 1e-9)
        frames = self.link.reader.frames if self.link else 0
        fps = (frames - getattr(self, "_frames_before", 0)) / period
        self._frames_before = frames
        self.pub_diag.publish(diagnostics(
            self, "parkact/rig", level, msg,
            (("port", self.p.port), ("link_up", self.link_up), ("frames_per_s", f"{fps:.0f}"),
             ("crc_errors", self.link.reader.bad_frames if self.link else 0), ("lost_frames", st.lost_frames),
             ("mcu_resets", st.mcu_resets), ("watchdog_trips", st.watchdog_trips),
             ("round_trip_p50_s", f"{st.round_trip_percentile_s(50):.6f}"),
             ("round_trip_p99_s", f"{st.round_trip_percentile_s(99):.6f}"),
             ("round_trip_receipt_p99_s", f"{st.round_trip_percentile_s(99, receipt=True):.6f}"),
             ("stale_commands", self.stale_commands), ("bad_commands", self.bad_commands),
             ("mcu_faults", "none" if last is None or not last.faults else
              ", ".join(n for b, n in proto.MCU_FAULTS.items() if last.faults & b)))))


def main(args=None) -> int:
    return run_node(RigNode, "rig", args)


if __name__ == "__main__":
    sys.exit(main())
