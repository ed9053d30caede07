"""The selector's vehicle interlocks (issue 17): the rules on their own, then the selector node
in a lockstep stack fed /parkact/vehicle."""
import pytest
import rclpy
from parkact_msgs.msg import ActuatorStatus, GearRequest, SelectorDecision, VehicleState

from parkact_bringup.stack import Stack
from parkact_common.codes import Gear, State
from parkact_common.config import config_path
from parkact_common.params_io import Reader, load_params
from parkact_ros.qos import DECISION_QOS, REQUEST_QOS, STATUS_QOS
from parkact_selector import interlocks as il
from ros_util import spin_until, start_stack

P_DEFAULT = il.parse_interlocks(Reader(load_params([config_path("selector.yaml")], "selector")).sub("interlocks"))


def _v(speed=0.0, brake=True, ign=True, valid=(True, True, True), at=0.0):
    return il.Vehicle(speed, brake, ign, *valid, received_s=at)


# ---------------------------------------------------------------------------- the rules
@pytest.mark.parametrize("gear, current, vehicle, now, verdict, words", [
    (Gear.NOT_P, Gear.P, _v(brake=True), 0.01, il.ACCEPT, "met"),
    (Gear.NOT_P, Gear.P, _v(brake=False), 0.01, il.REFUSE, "brake pressed"),
    (Gear.NOT_P, Gear.P, _v(valid=(True, False, True)), 0.01, il.REFUSE, "brake signal flagged invalid"),
    (Gear.NOT_P, Gear.P, _v(), 1.0, il.REFUSE, "brake signal missing"),          # stale
    (Gear.NOT_P, Gear.P, None, 1.0, il.REFUSE, "never received"),
    (Gear.P, Gear.NOT_P, _v(speed=2.0), 0.01, il.ACCEPT, "met"),
    (Gear.P, Gear.NOT_P, _v(speed=-20.0), 0.01, il.REFUSE, "above 3 km/h"),
    (Gear.P, Gear.NOT_P, _v(valid=(False, True, True)), 0.01, il.REFUSE, "speed flagged invalid"),
    (Gear.P, Gear.NOT_P, _v(), 1.0, il.REFUSE, "speed missing"),
    (Gear.R, Gear.NOT_P, _v(speed=10.0), 0.01, il.REFUSE, "forward"),
    (Gear.R, Gear.NOT_P, _v(speed=-10.0), 0.01, il.ACCEPT, "met"),
    (Gear.D, Gear.NOT_P, _v(speed=-10.0), 0.01, il.REFUSE, "backward"),
    (Gear.D, Gear.NOT_P, _v(speed=30.0), 0.01, il.ACCEPT, "met"),
    # the ignition off: nothing but P, whatever gear the actuator is in or on its way from
    (Gear.R, Gear.UNKNOWN, _v(ign=False), 0.01, il.REFUSE, "ignition is off"),
    (Gear.D, Gear.P, _v(ign=False), 0.01, il.REFUSE, "ignition is off"),
    (Gear.P, Gear.R, _v(ign=False), 0.01, il.ACCEPT, "met"),
    # ... an ignition flagged invalid is no reason either way
    (Gear.R, Gear.D, _v(ign=False, valid=(True, True, False)), 0.01, il.ACCEPT, "met"),
])
def test_each_rule_and_no_unknown_signal_is_permission(gear, current, vehicle, now, verdict, words):
    v, why = il.check(gear, current, vehicle, True, now, P_DEFAULT)
    assert v == verdict and words in why, why


def test_p_above_the_speed_is_held_when_deferred_and_a_bench_without_signals_is_free():
    deferring = il.InterlockParams(**{**P_DEFAULT.__dict__, "p_defer": True})
    assert il.check(Gear.P, Gear.NOT_P, _v(speed=20.0), True, 0.0, deferring)[0] == il.DEFER
    # require_vehicle false: never heard is a bench; heard once and gone is missing (refused)
    assert il.check(Gear.NOT_P, Gear.P, None, False, 0.0, P_DEFAULT)[0] == il.ACCEPT
    strict = il.InterlockParams(**{**P_DEFAULT.__dict__, "require_vehicle": True})
    assert il.check(Gear.NOT_P, Gear.P, None, False, 0.0, strict)[0] == il.REFUSE
    assert il.ignition_went_off(_v(ign=True), _v(ign=False))
    assert not il.ignition_went_off(_v(ign=True), _v(ign=False, valid=(True, True, False)))
    lenient = il.InterlockParams(**{**P_DEFAULT.__dict__, "only_p_with_ignition_off": False})
    assert il.check(Gear.R, Gear.UNKNOWN, _v(ign=False), True, 0.01, lenient)[0] == il.ACCEPT


class BusySelector:
    """The selector node in this process with a probe beside it on one executor that the test
    holds: the middleware takes samples while the executor does not (a selector descheduled
    beside a real-time stack: its DDS threads ran, its executor not)."""

    SIGNALS = dict(speed_kph=0.0, brake_pressed=True, speed_valid=True, brake_valid=True, ignition_valid=True)

    def __init__(self):
        from rclpy.executors import SingleThreadedExecutor

        from parkact_selector.selector_node import SelectorNode
        self.sel, self.probe = SelectorNode(), rclpy.create_node("busy_selector_probe")
        self.executor = SingleThreadedExecutor()
        for n in (self.sel, self.probe):
            self.executor.add_node(n)
        self.decisions, self.commands = [], []
        self.probe.create_subscription(SelectorDecision, "/parkact/selector/decision", self.decisions.append, DECISION_QOS)
        self.probe.create_subscription(GearRequest, "/parkact/gear_command", self.commands.append, REQUEST_QOS)
        self.pub_v = self.probe.create_publisher(VehicleState, "/parkact/vehicle", REQUEST_QOS)
        pub_s = self.probe.create_publisher(ActuatorStatus, "/parkact/status", STATUS_QOS)
        pub_s.publish(ActuatorStatus(state=int(State.READY), gear=int(Gear.NOT_P), target_gear=int(Gear.NOT_P)))
        assert self.spin_until(lambda: self.pub_v.get_subscription_count() > 0 and self.sel.status is not None)
        self.send(ignition_on=True)
        assert self.spin_until(lambda: self.sel.vehicle is not None and self.sel.vehicle.ignition_on)

    def send(self, **signals):
        self.pub_v.publish(VehicleState(source="test", **(self.SIGNALS | signals)))

    def spin_until(self, cond, timeout_s=5.0):
        import time
        deadline = time.monotonic() + timeout_s
        while not cond() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
        return cond()

    def close(self):
        for n in (self.sel, self.probe):
            n.destroy_node()


@pytest.fixture
def busy_selector():
    # named apart: a /selector of this process would be another stack's to the fixture below
    rclpy.init(args=["--ros-args", "-r", "selector:__node:=busy_selector"])
    try:
        b = BusySelector()
        yield b
        b.close()
    finally:
        rclpy.try_shutdown()


def test_a_busy_selector_judges_its_auto_p_on_the_signal_that_asked_for_it(busy_selector):
    """Judged at the take, the selector refused its own P, the speed in the very signal that
    turned the ignition off "0.11 s old"; judged as that signal was when it came, P goes out."""
    import time
    b = busy_selector
    b.send(ignition_on=False)
    time.sleep(0.3)                                        # the executor busy elsewhere: taken 0.3 s late
    assert b.spin_until(lambda: any(d.source.startswith("auto_p") for d in b.decisions))
    auto = next(d for d in b.decisions if d.source.startswith("auto_p"))
    assert auto.accepted, auto.reason
    assert b.spin_until(lambda: any(c.gear == Gear.P for c in b.commands))


def test_a_busy_selector_judges_a_shift_goal_on_the_newest_signals(busy_selector):
    """A Shift goal that waited beside the vehicle's signals (the bus sent on at 100 Hz) is
    judged on the newest of them, not on the one the executor took last."""
    import time

    from parkact_msgs.action import Shift
    from rclpy.action import ActionClient
    b = busy_selector
    client = ActionClient(b.probe, Shift, "/parkact/shift")
    assert b.spin_until(client.server_is_ready)
    b.send()
    assert b.spin_until(lambda: False, 0.05) is False
    sent = client.send_goal_async(Shift.Goal(gear=int(Gear.P)))
    for _ in range(30):                                    # the executor busy elsewhere for 0.3 s
        b.send()
        time.sleep(0.01)
    assert b.spin_until(sent.done)
    assert sent.result().accepted, b.sel.last_decision


# ---------------------------------------------------------------------------- the node
class Car:
    """A vehicle ECU at 100 Hz on /parkact/vehicle, a shifter on /parkact/gear_request."""

    def __init__(self):
        self.node = rclpy.create_node("car_probe")
        self.signals = dict(speed_kph=0.0, brake_pressed=False, ignition_on=True, speed_valid=True,
                            brake_valid=True, ignition_valid=True)
        self.sending = True
        self.pub_v = self.node.create_publisher(VehicleState, "/parkact/vehicle", REQUEST_QOS)
        self.pub_r = self.node.create_publisher(GearRequest, "/parkact/gear_request", REQUEST_QOS)
        self.status = None
        self.decisions = []
        self.node.create_subscription(ActuatorStatus, "/parkact/status", lambda m: setattr(self, "status", m), STATUS_QOS)
        self.node.create_subscription(SelectorDecision, "/parkact/selector/decision", self.decisions.append, DECISION_QOS)
        self.node.create_timer(0.01, self._send)

    def _send(self):
        if self.sending:
            self.pub_v.publish(VehicleState(source="test", **self.signals))

    def spin_until(self, cond, timeout_s=10.0):
        return spin_until(self.node, cond, timeout_s)

    def ask(self, gear):
        # the latest signals reach the selector first (0.05 s was short on a loaded machine: a
        # request once met the brake of two cycles before)
        self._send()
        self.spin_until(lambda: False, 0.2)
        n = len(self.decisions)
        # and one right before the request, as a vehicle bus sends them on: this process starved
        # between its 10 ms sends is otherwise a vehicle that went silent
        self._send()
        self.pub_r.publish(GearRequest(gear=int(gear), source="test"))
        assert self.spin_until(lambda: len(self.decisions) > n, 5.0)
        return self.decisions[-1]

    def ready_in(self, gear):
        s = self.status
        return s is not None and s.state == State.READY and s.gear == gear and s.target_gear == gear


@pytest.fixture(scope="module")
def car(tmp_path_factory):
    rclpy.init()
    st = Stack(log_dir=tmp_path_factory.mktemp("interlocks"))
    car = Car()
    try:
        start_stack(st, car.node)
        assert car.spin_until(lambda: car.ready_in(Gear.P), 30), st.logs()
        yield car
    finally:
        car.node.destroy_node()
        st.stop()
        rclpy.try_shutdown()


def test_leaving_p_needs_the_brake_and_p_needs_standstill(car):
    car.signals.update(brake_pressed=False, speed_kph=0.0)
    d = car.ask(Gear.NOT_P)
    assert not d.accepted and "leaving P needs the brake pressed" in d.reason
    assert car.spin_until(lambda: False, 0.3) is False and car.ready_in(Gear.P)       # no motion
    car.signals.update(brake_pressed=True)
    d = car.ask(Gear.NOT_P)
    assert d.accepted, d.reason
    assert car.spin_until(lambda: car.ready_in(Gear.NOT_P), 10)
    car.signals.update(speed_kph=25.0)
    d = car.ask(Gear.P)
    assert not d.accepted and "above 3 km/h" in d.reason
    assert car.ready_in(Gear.NOT_P)


def test_lost_vehicle_signals_are_no_permission_and_ignition_off_asks_for_p(car):
    car.signals.update(speed_kph=0.0, brake_pressed=True)
    if not car.ready_in(Gear.NOT_P):
        assert car.ask(Gear.NOT_P).accepted and car.spin_until(lambda: car.ready_in(Gear.NOT_P), 10)
    car.sending = False                                       # the vehicle goes silent
    car.spin_until(lambda: False, 0.2)
    d = car.ask(Gear.P)
    assert not d.accepted and "speed missing" in d.reason
    car.sending = True
    car.spin_until(lambda: False, 0.1)
    car.signals.update(ignition_on=False)                    # auto-P
    assert car.spin_until(lambda: any(x.source.startswith("auto_p") and x.accepted for x in car.decisions), 5)
    assert car.spin_until(lambda: car.ready_in(Gear.P), 10)
    d = car.ask(Gear.NOT_P)                                   # the brake pressed, but parked
    assert not d.accepted and "ignition is off" in d.reason, d.reason
    car.signals.update(ignition_on=True)
    car.spin_until(lambda: False, 0.1)


def test_a_request_for_later_cannot_pass_the_interlocks_unseen(car):
    car.signals.update(brake_pressed=True, speed_kph=0.0)
    car.spin_until(lambda: False, 0.05)
    n = len(car.decisions)
    msg = GearRequest(gear=int(Gear.NOT_P), source="test")
    msg.header.stamp.sec = 2_000_000_000                       # far in the future
    car.pub_r.publish(msg)
    assert car.spin_until(lambda: len(car.decisions) > n, 5)
    d = car.decisions[-1]
    assert not d.accepted and "bypasses the vehicle interlocks" in d.reason


def test_ros2_param_set_on_an_interlock_takes_effect_or_is_refused_with_the_reason(car):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    from parkact_ros.services import call_service

    def set_(name, value):
        cli = car.node.create_client(SetParameters, "/selector/set_parameters")
        resp = call_service(cli, SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]),
                            lambda t: rclpy.spin_once(car.node, timeout_sec=t), 10.0)
        assert resp is not None
        return resp.results[0]

    bad = set_("interlocks.p_max_speed_kph", 80.0)
    assert not bad.successful and "interlocks.p_max_speed_kph" in bad.reason
    if not car.ready_in(Gear.NOT_P):
        car.signals.update(brake_pressed=True, speed_kph=0.0)
        assert car.ask(Gear.NOT_P).accepted and car.spin_until(lambda: car.ready_in(Gear.NOT_P), 10)
    car.signals.update(speed_kph=8.0)
    assert not car.ask(Gear.P).accepted                          # 8 > 3 km/h
    assert set_("interlocks.p_max_speed_kph", 10.0).successful
    d = car.ask(Gear.P)
    assert d.accepted, d.reason                                  # 8 < 10 km/h: the new limit holds
    assert car.spin_until(lambda: car.ready_in(Gear.P), 10)
    assert set_("interlocks.p_max_speed_kph", 3.0).successful
    car.signals.update(speed_kph=0.0)


def test_a_p_held_for_the_speed_is_carried_out_once_the_car_stops(car):
    """``interlocks.p_defer``: P asked above the speed is held (its check runs only while a request
    is held), then carried out when the speed drops, within the defer timeout."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    from parkact_ros.services import call_service

    def set_(name, value):
        cli = car.node.create_client(SetParameters, "/selector/set_parameters")
        resp = call_service(cli, SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]),
                            lambda t: rclpy.spin_once(car.node, timeout_sec=t), 10.0)
        assert resp is not None and resp.results[0].successful, resp
    if not car.ready_in(Gear.NOT_P):
        car.signals.update(brake_pressed=True, speed_kph=0.0)
        assert car.ask(Gear.NOT_P).accepted and car.spin_until(lambda: car.ready_in(Gear.NOT_P), 10)
    set_("interlocks.p_defer", True)
    try:
        car.signals.update(speed_kph=20.0)
        d = car.ask(Gear.P)
        assert not d.accepted and "P held" in d.reason, d.reason
        car.spin_until(lambda: False, 0.5)
        assert car.ready_in(Gear.NOT_P)                            # held: nothing moved
        n = len(car.decisions)
        car.signals.update(speed_kph=1.0)
        assert car.spin_until(lambda: len(car.decisions) > n, 5.0)
        d = car.decisions[-1]
        assert d.accepted and "for the speed" in d.reason, d.reason
        assert car.spin_until(lambda: car.ready_in(Gear.P), 10)
    finally:
        set_("interlocks.p_defer", False)
        car.signals.update(speed_kph=0.0)
