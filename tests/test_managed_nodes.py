"""The nodes as a ROS user meets them: lifecycle transitions through the standard services,
``ros2 param set`` / ``describe`` through a real parameter client, ``/diagnostics``, and the
``parkact shift`` / ``parkact fault`` commands against a running stack."""
import os
import subprocess
import sys

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import State as LcState
from parkact_msgs.msg import ActuatorStatus, SelectorDecision
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.parameter import Parameter

from parkact_bringup.lifecycle import LifecycleClient
from parkact_bringup.stack import Stack
from parkact_common.codes import Gear, State
from parkact_common.params_io import load_params
from parkact_common.config import config_path
from parkact_ros.qos import DECISION_QOS, STATUS_QOS
from parkact_ros.services import call_service
from ros_util import spin_until, start_stack

CLI = [sys.executable, "-m", "parkact_cli.main"]


@pytest.fixture(scope="module")
def running():
    """A lockstep stack, brought up by the launcher, with a probe node beside it."""
    rclpy.init()
    node = rclpy.create_node("managed_probe")
    seen = {"status": None, "diag": {}, "decisions": []}
    node.create_subscription(ActuatorStatus, "/parkact/status", lambda m: seen.__setitem__("status", m), STATUS_QOS)
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: seen["diag"].update({s.name: s for s in m.status}), 10)
    node.create_subscription(SelectorDecision, "/parkact/selector/decision", seen["decisions"].append, DECISION_QOS)
    st = Stack(timing="lockstep")
    try:
        start_stack(st, node)
        assert spin_until(node, lambda: seen["status"] is not None and seen["status"].state == State.READY,
                          timeout_s=30), st.logs()
        yield st, node, seen
    finally:
        node.destroy_node()
        st.stop()
        rclpy.try_shutdown()


def _spin(node):
    return lambda t: rclpy.spin_once(node, timeout_sec=t)


def _set(node, target, name, value):
    cli = node.create_client(SetParameters, f"/{target}/set_parameters")
    resp = call_service(cli, SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]),
                        _spin(node), 10.0)
    assert resp is not None, f"no answer from /{target}/set_parameters"
    return resp.results[0]


def _get(node, target, name):
    cli = node.create_client(GetParameters, f"/{target}/get_parameters")
    resp = call_service(cli, GetParameters.Request(names=[name]), _spin(node), 10.0)
    return Parameter.from_parameter_msg(
        __import__("rcl_interfaces.msg", fromlist=["Parameter"]).Parameter(name=name, value=resp.values[0])).value


def test_the_managed_nodes_report_active_and_go_through_deactivate_and_back(running):
    st, node, seen = running
    for name in ("plant", "controller"):
        assert LifecycleClient(node, name, _spin(node)).state() == LcState.PRIMARY_STATE_ACTIVE
    ctl = LifecycleClient(node, "controller", _spin(node))
    ctl.deactivate()
    assert ctl.state() == LcState.PRIMARY_STATE_INACTIVE
    ctl.activate()
    assert ctl.state() == LcState.PRIMARY_STATE_ACTIVE


def test_a_transition_that_does_not_exist_from_the_state_is_refused_and_the_node_lives_on(running):
    """``ros2 service call /controller/change_state ... "{transition: {id: 1}}"`` on an active
    node (configure): rclpy raised out of the executor and the node died; it is refused."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState
    st, node, seen = running
    cli = node.create_client(ChangeState, "/controller/change_state")
    for _ in range(2):
        resp = call_service(cli, ChangeState.Request(transition=Transition(id=Transition.TRANSITION_CONFIGURE)),
                            _spin(node), 10.0)
        assert resp is not None and not resp.success
    st.check_alive()
    assert LifecycleClient(node, "controller", _spin(node)).state() == LcState.PRIMARY_STATE_ACTIVE
    assert "change_state refused: transition 1" in st.logs()["controller"]


def test_param_set_on_a_tunable_parameter_takes_effect_and_a_bad_value_is_refused_with_the_reason(running):
    st, node, seen = running
    kp = load_params([config_path("controller.yaml")], "controller")["gains"]["p_to_not_p"]["kp"]
    ok = _set(node, "controller", "gains.p_to_not_p.kp", kp * 0.5)
    assert ok.successful, ok.reason
    assert _get(node, "controller", "gains.p_to_not_p.kp") == pytest.approx(kp * 0.5)
    bad = _set(node, "controller", "gains.p_to_not_p.kp", -1.0)
    assert not bad.successful and "gains.p_to_not_p" in bad.reason
    assert _get(node, "controller", "gains.p_to_not_p.kp") == pytest.approx(kp * 0.5)    # unchanged
    # a cross-parameter rule of the core: the band to resume control must exceed the stop band
    tol = load_params([config_path("controller.yaml")], "controller")["stop"]["tolerance_m"]
    bad = _set(node, "controller", "stop.resume_band_m", tol / 2)
    assert not bad.successful and "resume_band_m" in bad.reason
    assert _set(node, "controller", "gains.p_to_not_p.kp", kp).successful
    # the move class's law: the PID back out of P, a law that does not exist refused, and the
    # braking curve's own parameters checked
    assert _set(node, "controller", "laws.p_to_not_p", "pid").successful
    assert _get(node, "controller", "laws.p_to_not_p") == "pid"
    bad = _set(node, "controller", "laws.p_to_not_p", "bang_bang")
    assert not bad.successful and "laws.p_to_not_p" in bad.reason
    bad = _set(node, "controller", "braking_curve.margin", 2.0)
    assert not bad.successful and "braking_curve.margin" in bad.reason
    assert _set(node, "controller", "laws.p_to_not_p", "braking_curve").successful


def test_param_set_on_a_read_only_parameter_and_on_use_sim_time_is_refused(running):
    st, node, seen = running
    r = _set(node, "plant", "motor.resistance_ohm", 1.1)
    assert not r.successful and "read-only" in r.reason.lower()
    r = _set(node, "controller", "use_sim_time", True)
    assert not r.successful and "use_sim_time" in r.reason


def test_param_set_on_the_plant_watchdog_reaches_its_diagnostics(running):
    st, node, seen = running
    assert _set(node, "plant", "node.diagnostics_period_s", 0.2).successful
    seen["diag"].clear()
    n = [0]

    def count():
        if "parkact/plant" in seen["diag"]:
            n[0] += 1
            seen["diag"].pop("parkact/plant")
        return n[0] >= 4
    import time
    t0 = time.monotonic()
    assert spin_until(node, count, timeout_s=5)
    assert time.monotonic() - t0 < 2.0          # 4 at 5 Hz, not at the file's 1 Hz


def test_describe_shows_the_file_comment_and_the_typed_range(running):
    st, node, seen = running
    cli = node.create_client(DescribeParameters, "/plant/describe_parameters")
    resp = call_service(cli, DescribeParameters.Request(names=["bridge.pwm_frequency_hz", "motor.resistance_ohm"]),
                        _spin(node), 10.0)
    pwm, r = resp.descriptors
    assert "4.3.1" in pwm.description                    # config/plant.yaml's comment
    assert pwm.floating_point_range and pwm.floating_point_range[0].from_value == 100.0
    assert r.read_only and "5.1" in r.description


def test_diagnostics_carry_each_nodes_state(running):
    st, node, seen = running
    assert spin_until(node, lambda: {"parkact/plant", "parkact/controller", "parkact/selector"} <= set(seen["diag"]),
                      timeout_s=5)
    plant = {kv.key: kv.value for kv in seen["diag"]["parkact/plant"].values}
    assert plant["timing"] == "lockstep" and plant["active"] == "True" and int(plant["steps"]) > 0
    ctl = {kv.key: kv.value for kv in seen["diag"]["parkact/controller"].values}
    status = seen["status"]
    assert ctl["state"] == "READY" and ctl["plant_clock"] == "lockstep", \
        (ctl, status and (status.faults, status.message), st.logs().get("controller", "")[-2000:])
    # the spring loading has taught the estimate the armature's resistance (0.7 ohm at 20 degC)
    assert int(ctl["armature_periods_learnt"]) > 50
    assert abs(float(ctl["armature_resistance_ohm"]) - 0.7) < 0.07, ctl


def _sim_per_wall(node, wall_s):
    """Simulated seconds per wall second on /clock over ``wall_s``."""
    import time
    from rosgraph_msgs.msg import Clock
    from parkact_ros.qos import CLOCK_QOS
    seen = []
    sub = node.create_subscription(Clock, "/clock", lambda m: seen.append((time.monotonic(), m.clock.sec + m.clock.nanosec * 1e-9)),
                                   CLOCK_QOS)
    try:
        assert spin_until(node, lambda: len(seen) > 10, timeout_s=10)
        seen.clear()
        t_end = time.monotonic() + wall_s
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.01)
    finally:
        node.destroy_subscription(sub)
    return (seen[-1][1] - seen[0][1]) / (seen[-1][0] - seen[0][0])


def _plant_diag(node, seen) -> dict:
    seen["diag"].pop("parkact/plant", None)
    assert spin_until(node, lambda: "parkact/plant" in seen["diag"], timeout_s=5)
    return {kv.key: kv.value for kv in seen["diag"]["parkact/plant"].values}


def test_the_default_stack_is_paced_at_its_real_time_factor_and_param_set_changes_it(running):
    st, node, seen = running
    # paced: the simulation never runs ahead of the wall clock (on a loaded machine it may fall
    # behind, and counts it: pacing_slips on /diagnostics)
    assert _sim_per_wall(node, 1.5) <= 1.02
    assert _set(node, "plant", "node.real_time_factor", 0.25).successful
    try:
        slips0 = _plant_diag(node, seen).get("pacing_slips", "0")
        slow = _sim_per_wall(node, 1.5)
        # never ahead of the new factor; behind it only on a machine too busy, which the plant
        # then says (its pacing slips)
        assert slow <= 0.26, slow
        assert slow > 0.2 or int(_plant_diag(node, seen)["pacing_slips"]) > int(slips0), slow
        bad = _set(node, "plant", "node.real_time_factor", -1.0)
        assert not bad.successful and "real_time_factor" in bad.reason
    finally:
        assert _set(node, "plant", "node.real_time_factor", 1.0).successful
    plant = _plant_diag(node, seen)
    assert float(plant["real_time_factor"]) == 1.0 and "pacing_slips" in plant


def test_parkact_shift_and_fault_against_the_running_stack(running):
    st, node, seen = running
    env = dict(os.environ)
    out = subprocess.run(CLI + ["shift", "notP"], capture_output=True, text=True, timeout=60, env=env)
    # (a controller found in FAULT here, 1 fresh-clone suite in 3: its status says which and why)
    status = seen["status"]
    assert out.returncode == 0 and out.stdout.startswith("ok: in NOT_P"), \
        (out.stdout + out.stderr, status and (State(status.state).name, status.faults, status.message),
         st.logs().get("controller", "")[-2000:])
    out = subprocess.run(CLI + ["fault", "power_loss"], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 0 and "power" in out.stdout.lower(), out.stdout + out.stderr
    assert spin_until(node, lambda: seen["status"].state == State.EMERGENCY, timeout_s=10)
    # an older refusal of another goal waits in the decision topic's history for a late joiner:
    # `parkact shift` must report its own
    from parkact_msgs.action import Shift
    from rclpy.action import ActionClient
    client = ActionClient(node, Shift, "/parkact/shift")
    assert client.wait_for_server(timeout_sec=10)
    fut = client.send_goal_async(Shift.Goal(gear=7))
    rclpy.spin_until_future_complete(node, fut, timeout_sec=10)
    assert fut.result() is not None and not fut.result().accepted
    assert spin_until(node, lambda: any("unknown gear code" in d.reason for d in seen["decisions"]), timeout_s=5)
    # refused at once, with the selector's reason
    out = subprocess.run(CLI + ["shift", "notP"], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 1 and "rejected: refused: EMERGENCY" in out.stderr, out.stdout + out.stderr
    out = subprocess.run(CLI + ["fault", "no_such_fault"], capture_output=True, text=True, timeout=30, env=env)
    assert out.returncode == 2 and "unknown fault" in out.stderr
    assert any(not d.accepted and d.source == "action" for d in seen["decisions"]) or \
        spin_until(node, lambda: any(not d.accepted for d in seen["decisions"]), timeout_s=3)
    assert Gear(seen["status"].gear) != Gear.NOT_P


def test_an_invalid_gear_goal_is_rejected_at_once_with_its_reason(running):
    from parkact_msgs.action import Shift
    from rclpy.action import ActionClient
    st, node, seen = running
    client = ActionClient(node, Shift, "/parkact/shift")
    assert client.wait_for_server(timeout_sec=10)
    n0 = len(seen["decisions"])
    fut = client.send_goal_async(Shift.Goal(gear=7))
    rclpy.spin_until_future_complete(node, fut, timeout_sec=10)
    assert fut.result() is not None and not fut.result().accepted
    # (what another client's request decided may still be on its way: this goal's is the gear 7)
    assert spin_until(node, lambda: any(d.gear == 7 for d in seen["decisions"][n0:]), timeout_s=5), \
        [d.reason for d in seen["decisions"][n0:]]
    d = next(d for d in seen["decisions"][n0:] if d.gear == 7)
    assert not d.accepted and "unknown gear code" in d.reason
