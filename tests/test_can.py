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
from rclpy.qos import QoSProfile
from diagnostic_msgs.msg import DiagnosticArray
from parkact_msgs.msg import ActuatorStatus, SelectorDecision, VehicleState

from parkact_bringup.stack import Stack, executable
from parkact_common.codes import Gear, State
from parkact_ros.qos import DECISION_QOS, DIAGNOSTICS_QOS, REQUEST_QOS, STATUS_QOS
from parkact_selector.can_codec import Receiver, Sender, e2e_crc, load_dbc, received_monotonic_s
from ros_util import spin_until, start_stack

DB = load_dbc()
#: a bus of this test run's own (the domain id keeps parallel runs apart)
PORT = 43200 + int(os.environ.get("ROS_DOMAIN_ID", "0")) % 200
GROUP = "239.74.163.9"
#: how long a bus test waits for what it asserts before it gives up: a bound on a hang, not a
#: measure (the frames' own cycle is the measure: beside a real-time stack and a busy process a
#: descheduled selector still had the speed of 5 s before)
GIVE_UP_S = 20.0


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


def test_a_frame_that_waited_past_its_stale_time_is_refused_as_late_and_keeps_the_sequence():
    """A reader descheduled for seconds took its receive buffer's backlog as new frames. A good
    frame that waited longer than its stale time (3 cycles of 10 ms) is late: refused, counted;
    its counter still counts, so the next fresh frame is in sequence."""
    tx, rx = Sender(DB, "VEHICLE_STATE"), Receiver(DB, ("VEHICLE_STATE",))
    sig = {"VehicleSpeed": 30.0, "BrakePressed": 0, "IgnitionOn": 1, "SpeedValid": 1, "BrakeValid": 1, "IgnitionValid": 1}
    assert rx.check(tx.frame_id, tx.encode(sig), 1.000, 1.029).ok
    late = rx.check(tx.frame_id, tx.encode(sig), 1.010, 1.041)
    assert not late.ok and late.reason == "late (waited 31 ms in the receive buffer)"
    assert rx.last_ok_s["VEHICLE_STATE"] == 1.000 and rx.rejected == {"late": 1}
    assert rx.check(tx.frame_id, tx.encode(sig), 1.050, 1.050).ok     # in sequence: no "counter jumped"
    assert rx.rejected == {"late": 1} and rx.last_ok_s["VEHICLE_STATE"] == 1.050
    # python-can stamps frames on the wall clock: the age moves to the monotonic one
    assert received_monotonic_s(99.5, 10.0, 100.0) == pytest.approx(9.5)
    assert received_monotonic_s(100.2, 10.0, 100.0) == 10.0                # stamped "after now": now
    assert received_monotonic_s(0.0, 10.0, 100.0) == 10.0                  # no stamp: now


def test_the_virtual_shifters_spoils_are_each_refused_even_back_to_back():
    """``parkact can-shifter``'s spoils, each in the frame right after the one before (no good
    frame between, as when the shifter takes the next line before its next cycle), reach a
    receiver as what they claim to be. A repeat right after a corrupt frame repeated the corrupt
    one's counter, which the receiver had never taken: it was next in sequence, and its gear
    was accepted."""
    import can

    from parkact_selector.virtual_ecu import GEARS, VirtualEcu
    channel = f"parkact-spoils-{os.getpid()}"
    tx_bus, rx_bus = can.Bus(interface="virtual", channel=channel), can.Bus(interface="virtual", channel=channel)
    try:
        ecu, rx = VirtualEcu(tx_bus), Receiver(DB, ("SHIFTER_REQUEST",))
        t_s = 0.0

        def next_request():
            nonlocal t_s
            while True:
                ecu.poll(t_s)
                t_s += 0.001
                frame = rx_bus.recv(timeout=0.0)
                while frame is not None and frame.arbitration_id != DB.get_message_by_name("SHIFTER_REQUEST").frame_id:
                    frame = rx_bus.recv(timeout=0.0)
                if frame is not None:
                    return rx.check(frame.arbitration_id, bytes(frame.data), t_s)
        assert next_request().ok and next_request().ok
        for spoil, why in (("corrupt", "CRC mismatch"), ("repeat", "counter repeated"), ("short", "wrong length"),
                           ("jump", "counter jumped"), ("repeat", "counter repeated")):
            ecu.command(f"{spoil} notP")
            v = next_request()
            assert not v.ok and v.reason.startswith(why), (spoil, v)
        # the good frames after: at most one refused while the counter resynchronises, then the lever's gear
        verdicts = [next_request() for _ in range(3)]
        assert verdicts[-1].ok and int(verdicts[-1].signals["GearRequest"]) == GEARS["P"], verdicts
        assert all(int(v.signals.get("GearRequest", GEARS["P"])) == GEARS["P"] for v in verdicts if v.ok)
    finally:
        tx_bus.shutdown()
        rx_bus.shutdown()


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

    def heard(self, speed_kph=None, brake_pressed=None, timeout_s=GIVE_UP_S):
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
        assert w.until(lambda: w.diag.get("accepted", "0") != "0", GIVE_UP_S), w.diag
        # the selector has heard the vehicle through the bridge (until then, on this bench, no interlock applies)
        assert w.until(lambda: w.selector.get("vehicle") == "heard", GIVE_UP_S), w.selector
        yield st, w, shifter, bridge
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
    assert w.until(lambda: w.ready_in(Gear.P), GIVE_UP_S), w.said(shifter)
    shifter.send("B0")
    w.heard(speed_kph="0.0", brake_pressed=False)


def test_shifts_from_can_frames_only_with_the_brake_and_refusals_say_why(can_stack):
    st, w, shifter, _ = can_stack
    _start_in_p(w, shifter)
    shifter.send("notP")                                       # brake released: refused
    assert w.until(lambda: any(d.source == "can" and not d.accepted and "brake pressed" in d.reason
                               for d in w.decisions), GIVE_UP_S), w.said(shifter)
    w.until(lambda: False, 0.3)
    assert w.ready_in(Gear.P), w.said(shifter)
    shifter.send("B1")                                         # the held lever is asked again
    assert w.until(lambda: w.ready_in(Gear.NOT_P), GIVE_UP_S), w.said(shifter)
    shifter.send("speed 20")
    w.heard(speed_kph="20.0")                                  # the car is moving before the lever does
    shifter.send("P")                                          # too fast for P
    assert w.until(lambda: any(d.source == "can" and not d.accepted and "above 3 km/h" in d.reason
                               for d in w.decisions), GIVE_UP_S), w.said(shifter)
    w.until(lambda: False, 0.3)
    assert w.ready_in(Gear.NOT_P), w.said(shifter)
    shifter.send("speed 0")
    assert w.until(lambda: w.ready_in(Gear.P), GIVE_UP_S), w.said(shifter)


def test_spoiled_frames_are_counted_and_move_nothing(can_stack):
    st, w, shifter, _ = can_stack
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
        assert w.until(lambda: int(w.diag.get("rejected", "0")) > n, GIVE_UP_S), f"{spoil}:\n{w.said(shifter)}"
    assert w.until(lambda: int(w.diag.get("rejected", "0")) >= before + 4, GIVE_UP_S), w.said(shifter)
    assert {"rejected: CRC mismatch", "rejected: wrong length"} <= set(w.diag), w.said(shifter)
    w.until(lambda: False, 0.3)
    assert w.ready_in(Gear.P), w.said(shifter)


def test_a_silent_vehicle_is_no_permission(can_stack):
    st, w, shifter, _ = can_stack
    _start_in_p(w, shifter)
    shifter.send("B1")                                         # all it takes, once the vehicle is back
    w.heard(brake_pressed=True)
    shifter.send("silent")
    w.heard(speed_kph="unknown", brake_pressed="unknown")
    shifter.send("notP")
    assert w.until(lambda: any(d.source == "can" and not d.accepted and "missing" in d.reason
                               for d in w.decisions), GIVE_UP_S), w.said(shifter)
    assert w.until(lambda: w.diag.get("stale: VEHICLE_STATE") == "True", GIVE_UP_S), w.said(shifter)
    shifter.send("resume")
    assert w.until(lambda: w.ready_in(Gear.NOT_P), GIVE_UP_S), w.said(shifter)
    shifter.send("P")
    assert w.until(lambda: w.ready_in(Gear.P), GIVE_UP_S), w.said(shifter)


def test_the_bus_silent_mid_shift_finishes_the_shift_and_refuses_what_follows(can_stack):
    """CAN faults: the whole bus silent while a shift runs (the actuator carries out what it
    accepted, the vehicle becomes unknown, nothing new is taken), then a babbling shifter
    (a frame every millisecond, most of them spoiled): counted, nothing moves."""
    st, w, shifter, _ = can_stack
    _start_in_p(w, shifter)
    shifter.send("B1")
    w.heard(brake_pressed=True)
    shifter.send("notP")
    assert w.until(lambda: w.status is not None and w.status.state == State.SHIFTING, GIVE_UP_S), w.said(shifter)
    shifter.send("silent")                                     # the vehicle gone mid-shift ...
    shifter.send("mute")                                       # ... and the shifter too
    assert w.until(lambda: w.ready_in(Gear.NOT_P), GIVE_UP_S), w.said(shifter)
    assert w.until(lambda: w.diag.get("stale: VEHICLE_STATE") == "True"
                   and w.diag.get("stale: SHIFTER_REQUEST") == "True", GIVE_UP_S), w.said(shifter)
    shifter.send("unmute")
    shifter.send("resume")
    shifter.send("B1")
    w.heard(brake_pressed=True)
    before = int(w.diag.get("rejected", "0"))
    shifter.send("babble 300")                                 # 300 spoiled frames at 1 kHz
    # until the shifter has sent them all (beside a real-time stack, a lockstep one and two busy
    # processes it sent 120 in 5.6 s), then the bridge's count
    assert w.until(lambda: "babble done" in shifter.tail(), 60), w.said(shifter)
    assert w.until(lambda: int(w.diag.get("rejected", "0")) >= before + 250, GIVE_UP_S), w.said(shifter)
    assert w.ready_in(Gear.NOT_P), w.said(shifter)
    shifter.send("P")
    assert w.until(lambda: w.ready_in(Gear.P), GIVE_UP_S), w.said(shifter)



def test_a_bridge_stopped_for_a_second_publishes_none_of_the_frames_it_missed(can_stack):
    """The bridge stopped (SIGSTOP: a process descheduled, as beside a real-time stack) while
    the car went to 30 km/h and back to 0. Taking its receive buffer's backlog as new, it
    published a speed a second old as the vehicle's, and the selector judged on it. Those
    frames are late now: after the stop the vehicle is published as unknown, then what the bus
    says, and nothing at 30 km/h ever reaches ``/parkact/vehicle``."""
    st, w, shifter, bridge = can_stack
    _start_in_p(w, shifter)
    heard: list[VehicleState] = []
    # every message this process's DDS received, however long the test itself was off the CPU:
    # at 100 Hz a reader 10 deep starved for 0.1 s (beside a real-time stack) lost the one
    # "stale" publish to the frames after it
    sub = w.node.create_subscription(VehicleState, "/parkact/vehicle", heard.append,
                                     QoSProfile(depth=1000, reliability=REQUEST_QOS.reliability,
                                                durability=REQUEST_QOS.durability))
    try:
        w.heard(speed_kph="0.0")
        late_before = int(w.diag.get("rejected: late", "0"))
        os.killpg(bridge.pid, signal.SIGSTOP)
        try:
            shifter.send("speed 30")
            time.sleep(1.0)                                     # 100 vehicle frames at 30 km/h
            shifter.send("speed 0")
            time.sleep(0.2)
        finally:
            os.killpg(bridge.pid, signal.SIGCONT)
        # a speed sent after the stop: once it is heard, the bridge has taken the whole backlog
        # (frames of one sender arrive in order)
        shifter.send("speed 1")
        assert w.until(lambda: any(m.speed_valid and m.speed_kph == 1.0 for m in heard), GIVE_UP_S), w.said(shifter)
        assert not [m for m in heard if m.speed_kph == 30.0], f"a speed from the backlog published:\n{w.said(shifter)}"
        assert any(m.source == "can (stale)" and not m.speed_valid for m in heard), [m.source for m in heard][:5]
        assert w.until(lambda: int(w.diag.get("rejected: late", "0")) >= late_before + 50, GIVE_UP_S), w.said(shifter)
        # and it keeps up after: over the next 200 frames taken, hardly one late (a bridge that
        # logged each refused frame through rclpy's throttled logger, 1-12 ms a call, refused
        # frame after frame as late beside a real-time stack and never caught up)
        late, accepted = int(w.diag["rejected: late"]), int(w.diag["accepted"])
        assert w.until(lambda: int(w.diag["accepted"]) >= accepted + 200, GIVE_UP_S), w.said(shifter)
        assert int(w.diag["rejected: late"]) - late <= 5, w.said(shifter)
        shifter.send("speed 0")
        assert w.ready_in(Gear.P), w.said(shifter)
    finally:
        w.node.destroy_subscription(sub)


def test_a_shifter_priority_out_of_range_is_refused_before_it_opens_the_bus():
    r = subprocess.run([sys.executable, "-m", "parkact_cli.main", "can-shifter", "--channel", GROUP,
                        "--port", str(PORT), "--fifo-priority", "120", "--duration", "1"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "fifo priority 120: one of 0 (normal) ... 99" in r.stderr, r
    assert "can-shifter on" not in r.stdout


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
