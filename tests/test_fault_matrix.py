"""The fault matrix over DDS (issue 7): the three node processes in lockstep, one row each.

The full matrix is ``parkact faults`` (every fault x phase, ~5 min); here each fault runs in
the phase where it is hardest to meet its requirement, plus the judge itself on made-up
observations (it must be able to fail).
"""
import numpy as np
import pytest
import rclpy

from parkact_common.codes import FaultBit, State
from parkact_sim.fault_judge import Observation, evaluate, load_spec
from parkact_bringup.fault_matrix_ros import run_stack_case

ROWS = [
    ("power_loss", "shift_p_to_not_p"),
    ("power_restore", "ready_not_p"),
    ("position_sensor_open", "shift_p_to_not_p"),
    ("position_sensor_stuck", "shift_not_p_to_p"),
    ("current_sensor_open", "shift_not_p_to_p"),
    ("cable_blocked", "shift_p_to_not_p"),
    ("controller_killed", "shift_p_to_not_p"),
    ("selector_killed", "ready_not_p"),
    ("plant_killed", "shift_not_p_to_p"),
    # the operating range (issue 18): the InjectFault codes 8-15 through the plant node
    ("cranking_dip", "shift_p_to_not_p"),
    ("undervoltage", "shift_not_p_to_p"),
    ("motor_open", "shift_not_p_to_p"),
    # a move out of P that loses its drive: MotorCommand.release_latch through the plant node
    ("undervoltage", "shift_p_to_not_p"),
    ("current_sensor_offset", "ready_not_p"),
    ("stuck_sensor_then_power_loss", "shift_p_to_not_p"),
    # the CAN selector (issue 17): the requests as frames through can_bridge
    ("can_bus_silent", "shift_p_to_not_p"),
    ("can_shifter_babbling", "ready_p"),
]


@pytest.fixture(scope="module")
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.mark.parametrize("fault, phase", ROWS)
def test_fault_row_over_dds_as_required(ros, fault, phase):
    row = run_stack_case(fault, phase)
    assert row.source == "stack"
    assert row.passed, row
    if fault not in ("selector_killed", "cranking_dip", "can_bus_silent", "can_shifter_babbling"):
        # (a dip ridden through detects nothing; nothing is to be detected of the CAN faults but the count)
        assert row.detect_s is not None and row.detect_s > 0.0, row


def _obs(driven, cable, state=State.FAULT, faults=FaultBit.POSITION_SENSOR, period_s=1e-3):
    t = np.arange(1, len(driven) + 1) * period_s
    return Observation(t_s=t, cable_m=np.asarray(cable, float), driven=np.asarray(driven, bool),
                       state=np.full(len(t), int(state)), final_state=state, final_faults=faults,
                       spring_loaded=True, period_s=period_s)


def test_the_judge_fails_a_late_cut_a_motor_left_on_and_motion_away_from_p():
    spec = load_spec()
    n = 50
    cable = np.full(n, 5e-3)
    on_until = lambda k: [i < k for i in range(n)]          # noqa: E731
    t_f = 0.01                                               # fault after sample 10
    ok = evaluate("position_sensor_open", "shift_p_to_not_p", _obs(on_until(12), cable), t_f, spec)
    assert ok.passed and ok.detect_s == pytest.approx(0.003)      # off from the 13th sample
    late = evaluate("position_sensor_open", "shift_p_to_not_p", _obs(on_until(20), cable), t_f, spec)
    assert not late.passed
    left_on = evaluate("position_sensor_open", "shift_p_to_not_p", _obs(on_until(n), cable), t_f, spec)
    assert not left_on.passed and "motor ON" in left_on.observed
    drifting = cable + np.where(np.arange(n) > 12, (np.arange(n) - 12) * 0.2e-3, 0.0)
    away = evaluate("position_sensor_open", "shift_p_to_not_p", _obs(on_until(12), drifting), t_f, spec)
    assert not away.passed and "further from P" in away.observed
    not_latched = evaluate("position_sensor_open", "shift_p_to_not_p",
                           _obs(on_until(12), cable, faults=FaultBit.NONE), t_f, spec)
    assert not not_latched.passed
    not_at_p = evaluate("power_loss", "ready_not_p", _obs(on_until(0), cable, State.EMERGENCY, FaultBit.POWER_LOSS),
                        t_f, spec)
    assert not not_at_p.passed
