"""ROS 2 node: the shifter and the vehicle on CAN. ``ros2 run parkact_selector can_bridge``.

Frames of ``config/can/parkact.dbc`` in through python-can (``interface``, ``channel``):
``SHIFTER_REQUEST`` becomes ``/parkact/gear_request`` (source ``can``; on a change of the lever,
and again every ``request_repeat_s`` while the actuator is not where it asks), ``VEHICLE_STATE``
becomes ``/parkact/vehicle``. Each is checked first (:mod:`parkact_selector.can_codec`: length,
CRC, alive counter, and its age: a frame that waited in the receive buffer past its stale time,
the bridge descheduled, is late); a refused frame is counted on ``/diagnostics`` by reason and
does nothing else. A vehicle frame gone stale (three cycles) is published once as all signals invalid: the
selector's interlocks then refuse what needs them. ``/parkact/status`` goes out as
``ACTUATOR_STATUS`` at its cycle time.
"""
from __future__ import annotations

import sys
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from parkact_msgs.msg import ActuatorStatus, GearRequest, VehicleState
from rclpy.node import Node

from parkact_common.config import config_path
from parkact_common.deadline import set_fifo_priority
from parkact_common.params_io import ParameterError, Reader
from parkact_ros.diagnostics import OK, WARN, diagnostics
from parkact_ros.node_main import run_node
from parkact_ros.parameters import TypedParameters
from parkact_ros.qos import DIAGNOSTICS_QOS, REQUEST_QOS, STATUS_QOS

from .can_codec import Receiver, Sender, load_dbc, open_bus, receive_buffer_bytes, received_monotonic_s

NODE_NAME = "can_bridge"


def _parse(raw) -> dict:
    r = Reader(raw)
    iface = r.choice("interface", ("socketcan", "udp_multicast", "virtual"))
    return {"interface": iface, "channel": str(r.raw("channel")), "port": r.integer("port", 1, 65535),
            "dbc": str(r.raw("dbc")), "stale_cycles": r.integer("stale_cycles", 1, 100),
            "request_repeat_s": r.number("request_repeat_s", 0.05, 60.0),
            "receive_buffer_bytes": r.integer("receive_buffer_bytes", 0, 1 << 30),
            "diagnostics_period_s": r.number("diagnostics_period_s", 0.05, 60.0),
            "refusal_log_period_s": r.number("refusal_log_period_s", 0.0, 3600.0),
            "fifo_priority": r.integer("fifo_priority", 0, 99)}


class CanBridge(Node):
    def __init__(self):
        super().__init__(NODE_NAME)
        self.parameters = TypedParameters(self, NODE_NAME, [config_path("can_bridge.yaml")], _parse)
        p = self.p = self.parameters.typed()
        self.db = load_dbc(p["dbc"] or None)
        self.rx = Receiver(self.db, ("SHIFTER_REQUEST", "VEHICLE_STATE"), p["stale_cycles"])
        self.tx_status = Sender(self.db, "ACTUATOR_STATUS")
        try:
            self.bus = open_bus(p["interface"], p["channel"], p["port"], p["receive_buffer_bytes"])
        except Exception as exc:                # python-can raises its own kinds and OSError
            raise ParameterError(f"parameter 'interface'/'channel': cannot open {p['interface']} {p['channel']}: {exc}")
        granted = receive_buffer_bytes(self.bus)
        if granted is not None:
            self.get_logger().info(f"{p['interface']} {p['channel']}: receive buffer {granted} bytes as the "
                                   f"kernel reports it (asked {p['receive_buffer_bytes']})")
        self.pub_req = self.create_publisher(GearRequest, "/parkact/gear_request", REQUEST_QOS)
        self.pub_vehicle = self.create_publisher(VehicleState, "/parkact/vehicle", REQUEST_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        self.create_subscription(ActuatorStatus, "/parkact/status", self.on_status, STATUS_QOS)
        self.status: ActuatorStatus | None = None
        self.lever: int | None = None           # the shifter's last requested gear
        self.lever_sent_s = 0.0
        self.vehicle_stale_sent = False
        self.refusal_log_due_s = 0.0
        self.lock = threading.Lock()
        steady = rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME)
        self.status_cycle_s = self.db.get_message_by_name("ACTUATOR_STATUS").cycle_time * 1e-3
        self.create_timer(p["diagnostics_period_s"], self.publish_diagnostics, clock=steady)
        self.running = True
        # one thread owns the bus: frames in, the staleness watch, the status frames out. As
        # executor timers (10 and 20 ms) they cost a wait-set rebuild each, a tenth of a core,
        # and a bridge with a share of a busy machine's core fell seconds behind its bus
        self.reader = threading.Thread(target=self.bus_loop, name="can_bus", daemon=True)
        self.reader.start()
        # every thread (the bus thread, the executor, the middleware's): a bridge at normal
        # priority beside a real-time stack and a lockstep one ran hundreds of ms behind its bus
        self.get_logger().info(f"scheduling: {set_fifo_priority(p['fifo_priority'])}")
        self.get_logger().info(f"CAN bridge on {p['interface']} {p['channel']}: "
                               f"{', '.join(m.name for m in self.db.messages)}")

    # ------------------------------------------------------------------ frames in
    def bus_loop(self):
        """Frames in as they come; at least every status cycle the watch and, when due, the
        status frame out."""
        next_status_s = time.monotonic()
        while self.running:
            try:
                frame = self.bus.recv(timeout=max(0.0, next_status_s - time.monotonic()))
            except Exception as exc:            # a bus gone (socketcan down): say so, keep trying
                self.get_logger().error(f"CAN receive failed: {exc}", throttle_duration_sec=5.0)
                time.sleep(0.1)
                frame = None
            now = time.monotonic()
            with self.lock:
                if frame is not None and not frame.is_error_frame and not frame.is_remote_frame:
                    self.take(frame.arbitration_id, bytes(frame.data),
                              received_monotonic_s(frame.timestamp, now, time.time()), now)
                self.watch(now)
            if now >= next_status_s:
                self.send_status()
                # on its cycle; after a stall, from now (no burst of the frames not sent)
                next_status_s = max(next_status_s + self.status_cycle_s, now)

    def take(self, frame_id: int, data: bytes, received_s: float, now_s: float):
        v = self.rx.check(frame_id, data, received_s, now_s)
        if not v.ok:
            # throttled here, not by rclpy: its throttled logger looks up its caller on every
            # call (1-12 ms), and a bridge refusing a late backlog frame by frame never caught up
            if v.name is not None and now_s >= self.refusal_log_due_s:
                self.refusal_log_due_s = now_s + self.p["refusal_log_period_s"]
                self.get_logger().warn(f"{v.name} refused: {v.reason} ({sum(self.rx.rejected.values())} "
                                       "refused in all)")
            return
        s = v.signals
        if v.name == "SHIFTER_REQUEST":
            gear = int(s["GearRequest"])
            if gear != self.lever:
                self.lever = gear
                self._request(gear, now_s)
        else:
            self.vehicle_stale_sent = False
            self.pub_vehicle.publish(VehicleState(
                speed_kph=float(s["VehicleSpeed"]), brake_pressed=bool(s["BrakePressed"]),
                ignition_on=bool(s["IgnitionOn"]), speed_valid=bool(s["SpeedValid"]),
                brake_valid=bool(s["BrakeValid"]), ignition_valid=bool(s["IgnitionValid"]), source="can"))

    def _request(self, gear: int, now_s: float):
        # unstamped: a live request, taken now (a stamp would schedule it on the plant's clock,
        # which in lockstep is sim time, not this node's)
        self.pub_req.publish(GearRequest(gear=gear, source="can"))
        self.lever_sent_s = now_s

    def watch(self, now: float):
        """Staleness: a silent vehicle is published once as unknown; a silent shifter's last
        lever stays (the selector holds the gear it has); a held lever is asked again. (Called
        with the lock held.)"""
        if self.rx.stale("VEHICLE_STATE", now) and self.rx.last_ok_s["VEHICLE_STATE"] is not None \
                and not self.vehicle_stale_sent:
            self.vehicle_stale_sent = True
            self.pub_vehicle.publish(VehicleState(source="can (stale)"))
            self.get_logger().warn("VEHICLE_STATE stale: published as unknown")
        st = self.status
        if (self.lever is not None and not self.rx.stale("SHIFTER_REQUEST", now) and st is not None
                and st.target_gear != self.lever and now - self.lever_sent_s > self.p["request_repeat_s"]):
            self._request(self.lever, now)

    # ------------------------------------------------------------------ frames out
    def on_status(self, msg: ActuatorStatus):
        self.status = msg

    def send_status(self):
        import can
        st = self.status
        if st is None:
            return
        data = self.tx_status.encode({"Gear": st.gear, "State": st.state, "Faults": st.faults & 0xFFFF,
                                      "Position": max(-32.768, min(32.767, st.position * 1e3)),
                                      "SpringLoaded": int(st.spring_loaded)})
        try:
            self.bus.send(can.Message(arbitration_id=self.tx_status.frame_id, data=data, is_extended_id=False))
        except Exception as exc:
            self.get_logger().error(f"CAN send failed: {exc}", throttle_duration_sec=5.0)

    def publish_diagnostics(self):
        now = time.monotonic()
        with self.lock:
            rejected = dict(self.rx.rejected)
            stale = {n: self.rx.stale(n, now) for n in ("SHIFTER_REQUEST", "VEHICLE_STATE")}
            accepted = self.rx.accepted
        self.pub_diag.publish(diagnostics(
            self, "parkact/can_bridge", WARN if rejected or any(stale.values()) else OK,
            f"{accepted} frames accepted, {sum(rejected.values())} refused",
            [("accepted", accepted), ("rejected", sum(rejected.values()))]
            + [(f"rejected: {k}", v) for k, v in sorted(rejected.items())]
            + [(f"stale: {k}", v) for k, v in stale.items()]))

    def close(self):
        self.running = False
        self.reader.join(timeout=1.0)
        self.bus.shutdown()


def main(args=None) -> int:
    return run_node(CanBridge, NODE_NAME, args, setup_errors=(ParameterError,))


if __name__ == "__main__":
    sys.exit(main())
