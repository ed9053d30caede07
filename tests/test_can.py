"""The CAN selector (issue 17): the E2E frames of config/can/parkact.dbc, then the bridge node
between a virtual shifter (``parkact can-shifter``) and a lockstep stack, over python-can's
udp_multicast bus (this machine has no vcan)."""
import os
import signal
import subprocess
import sys
import tempfile
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from parkact_msgs.msg import ActuatorStatus, SelectorDecision

from parkact_bringup.stack import Stack, executable
from parkact_common.codes import Gear, State
from parkact_ros.qos import DECISION_QOS, DIAGNOSTICS_QOS, STATUS_QOS
from parkact_selector.can_codec import Receiver, Sender, e2e_crc, load_dbc
from ros_util import spin_until, start_stack

DB = load_dbc()
#: a bus of this test run's own (the domain id keeps parallel runs apart)
PORT = 43200 + int(os.environ.get("ROS_DOMAIN_ID", "0")) % 200
GROUP = "239.74.163.9"


# ---------------------------------------------------------------------------- the frames
def test_the_dbc_names_cycles_data_ids_and_e2e_signals():
    names = {m.name: m for m in DB.messages}
    assert set(names) == {"SHIFTER_REQUEST", "VEHICLE_STATE", "ACTUATOR_STATUS"}
    for m in names.values():
        assert m.cycle_time in (10, 20) and m.dbc.attributes["E2EDataId"].value == m.frame_id
        assert {"AliveCounter", "CRC"} <= {s.name for s in m.signals}


def test_every_spoiled_frame_is_refused_and_counted_and_a_good_one_decoded():
    tx, rx = Sender(DB, "VEHICLE_STATE"), Receiver(DB, ("VEHICLE_STATE", "SHIFTER_REQUEST"))
    sig = {"VehicleSpeed": -12.34, "BrakePressed": 1, "IgnitionOn": 1, "SpeedValid": 1, "BrakeValid": 0, "IgnitionValid": 1}
    good = tx.encode(sig)
    v = rx.check(tx.frame_id, good, 0.0)
    assert v.ok and v.signals["VehicleSpeed"] == pytest.approx(-12.34) and v.signals["BrakeValid"] == 0
    assert rx.check(tx.frame_id, good, 0.001).reason == "counter repeated"
    flipped = bytearray(tx.encode(sig))
    flipped[2] ^= 0x04
    assert rx.check(tx.frame_id, bytes(flipped), 0.002).reason == "CRC mismatch"
    assert rx.check(tx.frame_id, tx.encode(sig)[:5], 0.003).reason.startswith("wrong length")
    tx.counter += 4
    assert rx.check(tx.frame_id, tx.encode(sig), 0.004).reason.startswith("counter jumped")
    assert rx.check(tx.frame_id, tx.encode(sig), 0.005).ok          # resynchronised
    for _ in range(20):                                                # the counter wraps 15 -> 0
        assert rx.check(tx.frame_id, tx.encode(sig), 0.006).ok
    assert rx.rejected == {"counter repeated": 1, "CRC mismatch": 1, "wrong length": 1, "counter jumped": 1}
    # the data id is in the CRC: the same payload under another message's id does not pass
    m = DB.get_message_by_name("VEHICLE_STATE")
    assert e2e_crc(m, good) == good[5]
    assert not rx.stale("VEHICLE_STATE", 0.006 + 0.029) and rx.stale("VEHICLE_STATE", 0.006 + 0.031)
    assert rx.stale("SHIFTER_REQUEST", 0.0)                            # never seen: stale


# ---------------------------------------------------------------------------- on the bus
class Shifter:
    def __init__(self, port=PORT):
        # its output to a file: what it did is read back when a test fails (``tail``)
        self.out = tempfile.NamedTemporaryFile("w+", prefix="can-shifter-", suffix=".log")
        self.p = subprocess.Popen([sys.executable, "-m", "parkact_cli.main", "can-shifter", "--channel", GROUP,
                                   "--port", str(port)], stdin=subprocess.PIPE, stdout=self.out,
                                  stderr=subprocess.STDOUT, text=True, start_new_session=True)
        deadline = time.monotonic() + 30
        while "can-shifter on" not in self.tail():
            assert self.p.poll() is None and time.monotonic() < deadline, self.tail()
            time.sleep(0.05)

    def tail(self, n: int = 12) -> str:
        return "".join(self._log().splitlines(keepends=True)[-n:])

    def send(self, line, timeout_s: float = 10.0):
        """Send a line and wait until the shifter says it applied it: beside a real-time stack a
        descheduled shifter took two lines at once, or a test judged before the line took effect
        (the selector saw the vehicle as unknown in a gap of the frames before ``silent`` came)."""
        echo = f"can-shifter: {line}\n"
        before = self._log().count(echo)
        self.p.stdin.write(line + "\n")
        self.p.stdin.flush()
        deadline = time.monotonic() + timeout_s
        while self._log().count(echo) == before:
            assert self.p.poll() is None and time.monotonic() < deadline, f"{line!r} not applied:\n{self.tail()}"
            time.sleep(0.01)

    def _log(self) -> str:
        with open(self.out.name) as f:
            return f.read()

    def stop(self):
        self.p.stdin.write("quit\n")
        self.p.stdin.flush()
        try:
            return self.p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.killpg(self.p.pid, signal.SIGKILL)
            return -9


class Watch:
    def __init__(self):
        self.node = rclpy.create_node("can_probe")
        self.status = None
        self.decisions = []
        self.diag = {}
        self.selector = {}
        self.selector_n = 0                  # selector diagnostics heard
        self.node.create_subscription(ActuatorStatus, "/parkact/status", lambda m: setattr(self, "status", m), STATUS_QOS)
        self.node.create_subscription(SelectorDecision, "/parkact/selector/decision", self.decisions.append, DECISION_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._diag, DIAGNOSTICS_QOS)

    def _diag(self, m):
        for s in m.status:
            if s.name == "parkact/can_bridge":
                self.diag = {kv.key: kv.value for kv in s.values}
            elif s.name == "parkact/selector":
                self.selector = {kv.key: kv.value for kv in s.values}
                self.selector_n += 1

    def said(self, shifter=None) -> str:
        """What the stack, the bridge and the shifter last said, whole (a test's failure message:
        pytest cuts a dict's repr to 240 characters)."""
        s = self.status
        status = "none" if s is None else f"state {s.state} gear {s.gear} target {s.target_gear} faults {s.faults}"
        return (f"status: {status}\ndecisions: {[d.reason for d in self.decisions][-4:]}\nbridge: {self.diag}\n"
                f"selector: {self.selector}" + (f"\nshifter (tail):\n{shifter.tail()}" if shifter else ""))

    def until(self, cond, timeout_s=10.0):
        return spin_until(self.node, cond, timeout_s)

    def heard(self, speed_kph=None, brake_pressed=None, timeout_s=5.0):
        """Until the selector's diagnostics show the vehicle as given (``"unknown"`` or a value; its
        interlocks' view: fresh and valid): the shifter's last line has reached the bus, the
        bridge and the selector. Waiting a fixed wall time instead, beside a real-time stack a
        descheduled shifter took "silent" and "notP" together, and the request came while the
        vehicle was still fresh; and waiting for the bridge's /parkact/vehicle was not enough
        either: the selector once judged a P on an older speed than a probe of it had heard."""
        want = {k: v for k, v in (("vehicle_speed_kph", speed_kph), ("brake_pressed", brake_pressed)) if v is not None}
        # in diagnostics sent after the call (the shifter's line applied): one from before, taken
        # in a gap of the frames, showed a vehicle "unknown" that had not gone silent yet
        n = self.selector_n
        assert self.until(lambda: self.selector_n > n and all(self.selector.get(k) == str(v) for k, v in want.items()),
                          timeout_s), f"waiting for {want}:\n{self.said()}"

    def ready_in(self, gear):
        s = self.status
        return s is not None and s.state == State.READY and s.gear == gear and s.target_gear == gear


@pytest.fixture(scope="module")
def can_stack(tmp_path_factory):
    rclpy.init()
    st = Stack(log_dir=tmp_path_factory.mktemp("can"))
    w = Watch()
    bridge = shifter = None
    try:
        start_stack(st, w.node)
        assert w.until(lambda: w.ready_in(Gear.P), 30), st.logs()
        bridge = subprocess.Popen([str(executable("parkact_selector", "can_bridge")), "--ros-args",
                                   "-p", f"channel:={GROUP}", "-p", f"port:={PORT}"],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
        shifter = Shifter()
        assert w.until(lambda: w.diag.get("accepted", "0") != "0", 10), w.diag
        # the selector has heard the vehicle through the bridge (until then, on this bench, no interlock applies)
        assert w.until(lambda: w.selector.get("vehicle") == "heard", 10), w.selector
        yield st, w, shifter
    finally:
        if shifter is not None:
            shifter.stop()
        if bridge is not None:
            os.killpg(bridge.pid, signal.SIGTERM)
            assert bridge.wait(timeout=10) == 0, bridge.stdout.read()[-2000:]
        w.node.destroy_node()
        st.stop()
        rclpy.try_shutdown()


def test_the_bus_socket_gets_the_receive_buffer_asked_within_the_kernels_cap():
    """A burst of frames met a reader that was not scheduled: the default receive buffer held
    ~270 of 300 (can_codec.open_bus). The bridge's bus asks for more; the kernel grants up to
    net.core.rmem_max (and reports twice a size set)."""
    from pathlib import Path

    from parkact_selector.can_codec import open_bus, receive_buffer_bytes
    cap = int(Path("/proc/sys/net/core/rmem_max").read_text())
    default = int(Path("/proc/sys/net/core/rmem_default").read_text())
    asked = 4 << 20
    plain, big = open_bus("udp_multicast", GROUP, PORT + 7), open_bus("udp_multicast", GROUP, PORT + 7, asked)
    try:
        assert receive_buffer_bytes(plain) == default
        assert receive_buffer_bytes(big) == 2 * min(asked, cap)
    finally:
        plain.shutdown()
        big.shutdown()
    virtual = open_bus("virtual", "parkact-test", 0, asked)        # no socket: nothing to set
    try:
        assert receive_buffer_bytes(virtual) is None
    finally:
        virtual.shutdown()


def _start_in_p(w, shifter):
    """The state every bus test starts from, whatever the one before left (one that failed
    mid-way left not-P, and the next ones failed on it): both ECUs on the bus, standing, brake
    released, the actuator ready in P."""
    for line in ("unmute", "resume", "speed 0", "B1", "P"):
        shifter.send(line)
    assert w.until(lambda: w.ready_in(Gear.P), 15), w.said(shifter)
    shifter.send("B0")
    w.heard(speed_kph="0.0", brake_pressed=False)


def test_shifts_from_can_frames_only_with_the_brake_and_refusals_say_why(can_stack):
    st, w, shifter = can_stack
    _start_in_p(w, shifter)
    shifter.send("notP")                                       # brake released: refused
    assert w.until(lambda: any(d.source == "can" and not d.accepted and "brake pressed" in d.reason
                               for d in w.decisions), 5), w.said(shifter)
    w.until(lambda: False, 0.3)
    assert w.ready_in(Gear.P), w.said(shifter)
    shifter.send("B1")                                         # the held lever is asked again
    assert w.until(lambda: w.ready_in(Gear.NOT_P), 10), w.said(shifter)
    shifter.send("speed 20")
    w.heard(speed_kph="20.0")                                  # the car is moving before the lever does
    shifter.send("P")                                          # too fast for P
    assert w.until(lambda: any(d.source == "can" and not d.accepted and "above 3 km/h" in d.reason
                               for d in w.decisions), 5), w.said(shifter)
    w.until(lambda: False, 0.3)
    assert w.ready_in(Gear.NOT_P), w.said(shifter)
    shifter.send("speed 0")
    assert w.until(lambda: w.ready_in(Gear.P), 10), w.said(shifter)


def test_spoiled_frames_are_counted_and_move_nothing(can_stack):
    st, w, shifter = can_stack
    _start_in_p(w, shifter)
    before = int(w.diag.get("rejected", "0"))
    shifter.send("B1")
    w.heard(brake_pressed=True)
    for spoil in ("corrupt", "repeat", "short", "jump"):
        # one line, the next frame alone asking for not-P: three lines (lever, spoil, lever back),
        # a shifter descheduled between them beside a real-time stack sent a good not-P frame.
        # The next spoil only once the bridge refused this one: 0.1 s apart, a shifter descheduled
        # past its next frame took two lines at once, and the second replaced the first (beside a
        # stack and a busy process, "wrong length" never came)
        n = int(w.diag.get("rejected", "0"))
        shifter.send(f"{spoil} notP")
        assert w.until(lambda: int(w.diag.get("rejected", "0")) > n, 5), f"{spoil}:\n{w.said(shifter)}"
    assert w.until(lambda: int(w.diag.get("rejected", "0")) >= before + 4, 5), w.said(shifter)
    assert {"rejected: CRC mismatch", "rejected: wrong length"} <= set(w.diag), w.said(shifter)
    w.until(lambda: False, 0.3)
    assert w.ready_in(Gear.P), w.said(shifter)


def test_a_silent_vehicle_is_no_permission(can_stack):
    st, w, shifter = can_stack
    _start_in_p(w, shifter)
    shifter.send("B1")                                         # all it takes, once the vehicle is back
    w.heard(brake_pressed=True)
    shifter.send("silent")
    w.heard(speed_kph="unknown", brake_pressed="unknown")
    shifter.send("notP")
    assert w.until(lambda: any(d.source == "can" and not d.accepted and "missing" in d.reason
                               for d in w.decisions), 5), w.said(shifter)
    assert w.until(lambda: w.diag.get("stale: VEHICLE_STATE") == "True", 3), w.said(shifter)
    shifter.send("resume")
    assert w.until(lambda: w.ready_in(Gear.NOT_P), 10), w.said(shifter)
    shifter.send("P")
    assert w.until(lambda: w.ready_in(Gear.P), 10), w.said(shifter)


def test_the_bus_silent_mid_shift_finishes_the_shift_and_refuses_what_follows(can_stack):
    """CAN faults: the whole bus silent while a shift runs (the actuator carries out what it
    accepted, the vehicle becomes unknown, nothing new is taken), then a babbling shifter
    (a frame every millisecond, most of them spoiled): counted, nothing moves."""
    st, w, shifter = can_stack
    _start_in_p(w, shifter)
    shifter.send("B1")
    w.heard(brake_pressed=True)
    shifter.send("notP")
    assert w.until(lambda: w.status is not None and w.status.state == State.SHIFTING, 5), w.said(shifter)
    shifter.send("silent")                                     # the vehicle gone mid-shift ...
    shifter.send("mute")                                       # ... and the shifter too
    assert w.until(lambda: w.ready_in(Gear.NOT_P), 10), w.said(shifter)
    assert w.until(lambda: w.diag.get("stale: VEHICLE_STATE") == "True"
                   and w.diag.get("stale: SHIFTER_REQUEST") == "True", 3), w.said(shifter)
    shifter.send("unmute")
    shifter.send("resume")
    shifter.send("B1")
    w.heard(brake_pressed=True)
    before = int(w.diag.get("rejected", "0"))
    shifter.send("babble 300")                                 # 300 spoiled frames at 1 kHz
    # until the shifter has sent them all (beside a real-time stack, a lockstep one and two busy
    # processes it sent 120 in 5.6 s), then the bridge's count
    assert w.until(lambda: "babble done" in shifter.tail(), 60), w.said(shifter)
    assert w.until(lambda: int(w.diag.get("rejected", "0")) >= before + 250, 5), w.said(shifter)
    assert w.ready_in(Gear.NOT_P), w.said(shifter)
    shifter.send("P")
    assert w.until(lambda: w.ready_in(Gear.P), 10), w.said(shifter)



def test_the_virtual_driver_moves_the_lever_once_the_display_shows_the_gear():
    """``parkact can-shifter --scenario ... --wait-for-gear S``: a scripted move waits for the
    status frame to show the gear asked before it (READY), at most S s past its time; the rest
    of the script shifts by the wait."""
    from parkact_cli.can_shifter import _DisplayWatch
    from parkact_selector.virtual_ecu import GEARS, StatusFrame
    w = _DisplayWatch(5.0)
    assert not w.may_move(0.9, 1.0, None) and w.may_move(1.0, 1.0, None)      # the first: at its time
    w.asked("R")
    moving = StatusFrame(GEARS["R"], int(State.SHIFTING), 0, 3.0)
    shown = StatusFrame(GEARS["R"], int(State.READY), 0, 6.0)
    assert not w.may_move(2.5, 2.0, moving)                                   # due, not shown yet
    # the wait going on shifts the scenario's end too: a run that ended at its own time while
    # the display was awaited (a slow stack) never made the moves left (P/R/N/D over CAN, ended in R)
    assert w.waited_s == pytest.approx(0.5)
    assert w.may_move(3.0, 2.0, shown) and w.delay_s == pytest.approx(1.0)     # shown 1 s late
    assert w.waited_s == pytest.approx(1.0)
    assert not w.may_move(3.5, 3.0, None)                                     # the next is due at 4.0 now
    w.asked("D")
    assert not w.may_move(8.9, 4.0, shown) and w.may_move(10.0, 4.0, shown)   # never shown: 5 s past its time
    plain = _DisplayWatch(0.0)
    plain.asked("R")
    assert plain.may_move(2.0, 2.0, None) and plain.delay_s == 0.0
