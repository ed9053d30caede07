"""Bad input, property-based (issue 7): scenario YAML, parameter YAML, gear codes, motor
commands and corrupt MCAP files give a clear error of the documented kind, never another
exception, never motion.
"""
import copy
import math
import time

import pytest
import rclpy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from parkact_common.codes import SUPPORTED_GEARS, Gear, State
from parkact_common.config import config_path
from parkact_common.params_io import ParameterError, load_params, recorded_ranges
from parkact_controller.params import parse_controller_params
from parkact_plant.params import parse_plant_params
from parkact_plant.plant import Plant, command_error
from parkact_selector.validation import validate
from parkact_sim.scenario import Scenario, ScenarioError, load_scenario, parse_scenario

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# values a YAML file can hold, with the awkward ones over-represented
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**20, 10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e308, -1e308, 1e-308, float("nan"), float("inf"), "", "P", "notP", "nan", "12"]),
    st.text(max_size=12))
values = st.recursive(scalars, lambda ch: st.lists(ch, max_size=4) | st.dictionaries(st.text(max_size=8), ch, max_size=4),
                      max_leaves=12)


# ---------------------------------------------------------------------------- scenarios
event = st.dictionaries(st.sampled_from(["t", "gear", "fault", "reset", "colour"]), values, max_size=3)
scenario_doc = st.fixed_dictionaries({}, optional={
    "description": values, "duration_s": values, "events": st.lists(event, max_size=5) | values,
    "plant": values, "controller": values, "extra": values})


@FUZZ
@given(scenario_doc)
def test_any_scenario_document_is_parsed_or_refused_with_the_reason(doc):
    try:
        sc = parse_scenario(doc)
    except ScenarioError as exc:
        assert str(exc).startswith("scenario ") and "\n" not in str(exc)
        return
    assert isinstance(sc, Scenario) and 0 < sc.duration_s <= 3600
    for ev in sc.events:
        assert math.isfinite(ev.t_s) and 0 <= ev.t_s <= sc.duration_s
        if ev.kind == "gear":
            assert Gear(ev.value) in SUPPORTED_GEARS


@FUZZ
@given(st.text(max_size=200) | st.binary(max_size=200).map(lambda b: b.decode("latin-1")))
def test_any_scenario_file_text_is_loaded_or_refused(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("sc") / "s.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    try:
        load_scenario(str(path))
    except ScenarioError as exc:
        assert "\n" not in str(exc)


def test_a_scenario_with_bad_overrides_is_refused_before_any_node_starts():
    with pytest.raises(ScenarioError, match="plant: parameter 'motor.resistance_ohm'"):
        parse_scenario({"duration_s": 1.0, "plant": {"motor": {"resistance_ohm": -1.0}}})
    with pytest.raises(ScenarioError, match="controller: parameter"):
        parse_scenario({"duration_s": 1.0, "controller": {"supervisor": {"rated_current_a": "eight"}}})


# ---------------------------------------------------------------------------- parameters
def _leaves(d, prefix=()):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, prefix + (k,))
        else:
            yield prefix + (k,)


PLANT_RAW = load_params([config_path("plant.yaml")], "plant")
CONTROLLER_RAW = load_params([config_path("controller.yaml")], "controller")


def _mutated(raw, data):
    doc = copy.deepcopy(raw)
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(sorted(_leaves(raw))))
        node = doc
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = data.draw(values)
    return doc


def _runs_plant(params):
    plant = Plant(params)
    for _ in range(20):
        out = plant.step(1e-3, 6.0)
    assert math.isfinite(out.truth.cable_position_m) and math.isfinite(out.truth.motor_current_a)


def _runs_controller(params):
    from parkact_controller.actuator import ActuatorController
    ctl = ActuatorController(params)
    for k in range(20):
        cmd = ctl.update(k * 1e-3, 15e-3, k * 1e-3, 0.0, k * 1e-3)
        assert math.isfinite(cmd.voltage_v) and abs(cmd.voltage_v) <= params.supply_voltage_v


@pytest.mark.parametrize("raw, parse, runs", [(PLANT_RAW, parse_plant_params, _runs_plant),
                                              (CONTROLLER_RAW, parse_controller_params, _runs_controller)],
                         ids=["plant", "controller"])
@FUZZ
@given(data=st.data())
def test_parameters_out_of_range_are_refused_by_name(raw, parse, runs, data):
    try:
        params = parse(_mutated(raw, data))
    except ParameterError as exc:
        assert "parameter" in str(exc), exc
        return
    runs(params)         # accepted: a value let through must be one the core can use


def test_every_plant_parameter_at_either_end_of_its_range_runs_the_core():
    """The ranges are the promise: a value on its bound is accepted and simulated, one past it is
    refused by name (hypothesis found a 1e-200 gear ratio and a 1e200 screw lead that overflowed)."""
    ranges = recorded_ranges(parse_plant_params, PLANT_RAW)
    checked = 0
    for name, (lo, hi) in sorted(ranges.items()):
        if name.startswith(("node.", "gearboxes.")):
            continue
        path = name.split(".")
        for value in (lo, hi):
            if not math.isfinite(value):
                continue
            doc = copy.deepcopy(PLANT_RAW)
            node = doc
            for k in path[:-1]:
                node = node[k]
            node[path[-1]] = int(value) if isinstance(node[path[-1]], int) else value
            try:
                params = parse_plant_params(doc)
            except ParameterError as exc:
                # a bound can still conflict with another value (a runner's travel beyond the pot)
                assert "parameter '" in str(exc)
                continue
            _runs_plant(params)
            checked += 1
    assert checked > 40


# ---------------------------------------------------------------------------- gear codes
@FUZZ
@given(st.one_of(st.integers(-2**40, 2**40), st.floats(allow_nan=True), st.text(max_size=5), st.none(),
                 st.sampled_from([0, 1, 2, 3, 4, 255, 256, -1, "0", "P"])),
       st.sampled_from([None, *State]), st.booleans())
def test_any_gear_code_is_accepted_only_if_supported_and_allowed(code, state, loaded):
    ok, why = validate(code, state, loaded)
    assert isinstance(why, str) and why
    if ok:
        assert int(code) in {int(g) for g in SUPPORTED_GEARS}
        assert state not in (None, State.FAULT, State.EMERGENCY)
    else:
        assert why.startswith("refused")


# ---------------------------------------------------------------------------- motor commands
@FUZZ
@given(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30),
                 st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e300, -1e300, 12.0, -12.0,
                                  12.000001, "3", None, True])),
       st.booleans())
def test_a_motor_command_is_carried_out_only_if_finite_and_within_supply(voltage, enable):
    err = command_error(voltage, enable, 12.0)
    number = isinstance(voltage, (int, float)) and not isinstance(voltage, bool)
    valid = number and math.isfinite(voltage) and abs(voltage) <= 12.0
    assert (err is None) == valid, (voltage, err)
    if err is None:
        plant = Plant(parse_plant_params(PLANT_RAW))
        out = plant.step(1e-3, float(voltage), enable)
        assert math.isfinite(out.truth.motor_current_a)
    else:
        assert "motor command" in err


def test_bad_motor_commands_over_dds_turn_the_bridge_off_and_nothing_moves(tmp_path):
    """A real plant process (real time) fed NaN, +-inf and huge voltages with enable set."""
    from parkact_msgs.msg import MotorCommand, PlantState

    from parkact_ros.qos import CONTROL_PUB_QOS, TRUTH_QOS
    from parkact_bringup.stack import Stack
    from ros_util import spin_until
    rclpy.init()
    stack = Stack(timing="realtime", log_dir=tmp_path)
    try:
        stack.start(names=("plant",))
        node = rclpy.create_node("fuzz_commands")
        stack.bring_up(node, lambda t: rclpy.spin_once(node, timeout_sec=t))
        states = []
        node.create_subscription(PlantState, "/parkact/plant/state", states.append, TRUTH_QOS)
        pub = node.create_publisher(MotorCommand, "/parkact/motor_command", CONTROL_PUB_QOS)
        assert spin_until(node, lambda: pub.get_subscription_count() > 0 and states, timeout_s=20)
        x0 = states[-1].drive_runner_position
        for v in (float("nan"), float("inf"), -float("inf"), 1e300, -1e300, 12.5):
            end = time.monotonic() + 0.15
            while time.monotonic() < end:
                msg = MotorCommand()
                msg.voltage, msg.enable = v, True
                pub.publish(msg)
                rclpy.spin_once(node, timeout_sec=0.005)
        n0 = len(states)
        assert spin_until(node, lambda: len(states) > n0 + 20, timeout_s=10)
        stack.check_alive()
        # never driven (the watchdog may brake, at 0 V, once the refused commands stop)
        assert not any(s.bridge_enabled and s.motor_voltage != 0.0 for s in states)
        assert max(abs(s.drive_runner_position - x0) for s in states) < 1e-6
        assert all(abs(s.motor_current) < 1e-6 for s in states)
        log = (tmp_path / "plant.log").read_text()
        assert "not finite: bridge off" in log and "beyond the +-12 V supply: bridge off" in log
        assert "Traceback" not in log
        node.destroy_node()
    finally:
        stack.stop()
        rclpy.try_shutdown()


# ---------------------------------------------------------------------------- MCAP files
@pytest.fixture(scope="module")
def good_bag(tmp_path_factory):
    from test_recording import _synthetic_bag
    path = tmp_path_factory.mktemp("bag") / "good.mcap"
    _synthetic_bag(path)
    return path.read_bytes()


damage = st.one_of(
    st.tuples(st.just("cut"), st.floats(0.0, 1.0)),
    st.tuples(st.just("flip"), st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), min_size=1, max_size=8)),
    st.tuples(st.just("insert"), st.tuples(st.floats(0.0, 1.0), st.binary(min_size=1, max_size=64))))


def _damaged(data: bytes, how) -> bytes:
    kind, arg = how
    if kind == "cut":
        return data[:int(arg * len(data))]
    if kind == "flip":
        b = bytearray(data)
        for pos, x in arg:
            k = min(int(pos * len(b)), len(b) - 1)
            b[k] ^= x
        return bytes(b)
    pos, junk = arg
    k = int(pos * len(data))
    return data[:k] + junk + data[k:]


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(damage)
def test_a_damaged_bag_is_read_recovered_or_refused_and_never_written(tmp_path, good_bag, how):
    from parkact_bag.reader import read_bag
    from parkact_bag.schema import BagError
    from parkact_bag.report import report
    path = tmp_path / "damaged.mcap"
    blob = _damaged(good_bag, how)
    path.write_bytes(blob)
    try:
        bag = read_bag(path)
        report(bag)
    except BagError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc)
    assert path.read_bytes() == blob
