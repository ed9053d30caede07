"""A Shift goal followed through the controller's statuses (no ROS): the selector's action
result from what a subscriber that loses statuses still gets."""
import math

from parkact_common.codes import Gear, State
from parkact_selector.shift_goal import ShiftGoal

U = Gear.UNKNOWN


def feed(goal, statuses):
    """Each status (state, gear, target, stamp_s, state_since_s); the outcome of the first that
    settles the goal, or None."""
    for state, gear, target, stamp_s, since_s in statuses:
        out = goal.on_status(state, gear, target, 12e-3 if gear == Gear.NOT_P else 0.0, "m", stamp_s, since_s)
        if out is not None:
            return out
    return None


def test_every_status_seen_times_the_shift_from_shifting_to_ready():
    goal = ShiftGoal(Gear.NOT_P, False, sent_after_s=9.0)
    out = feed(goal, [(State.SHIFTING, Gear.P, Gear.NOT_P, 10.0, 10.0), (State.SHIFTING, U, Gear.NOT_P, 10.03, 10.0),
                      (State.READY, Gear.NOT_P, Gear.NOT_P, 10.141, 10.141)])
    assert out.success and abs(out.duration_s - 0.141) < 1e-9


def test_the_edges_lost_the_shift_is_still_timed_by_when_each_state_was_entered():
    """A starved subscriber's first SHIFTING is a 20 Hz one 50 ms in, its first READY one 40 ms
    after the move ended: timed by the stamps, 0.091 s; by ``state_since``, 0.141 s."""
    goal = ShiftGoal(Gear.NOT_P, False, sent_after_s=9.0)
    out = feed(goal, [(State.SHIFTING, U, Gear.NOT_P, 10.05, 10.0),
                      (State.READY, Gear.NOT_P, Gear.NOT_P, 10.181, 10.141)])
    assert out.success and abs(out.duration_s - 0.141) < 1e-9


def test_a_ready_entered_after_the_goal_ends_it_though_its_whole_shift_was_unseen():
    goal = ShiftGoal(Gear.NOT_P, False, sent_after_s=9.0)
    out = feed(goal, [(State.READY, Gear.NOT_P, Gear.NOT_P, 10.3, 10.141)])
    assert out is not None and out.success and math.isnan(out.duration_s)   # its start unknown: not 0


def test_a_ready_from_before_the_goal_does_not_end_it():
    goal = ShiftGoal(Gear.NOT_P, False, sent_after_s=9.0)
    assert feed(goal, [(State.READY, Gear.NOT_P, Gear.NOT_P, 9.0, 8.5)]) is None


def test_a_fault_is_dated_when_it_latched():
    goal = ShiftGoal(Gear.NOT_P, False, sent_after_s=9.0)
    out = feed(goal, [(State.SHIFTING, Gear.P, Gear.NOT_P, 10.0, 10.0), (State.FAULT, U, Gear.NOT_P, 10.4, 10.35)])
    assert not out.success and abs(out.duration_s - 0.35) < 1e-9


def test_a_status_without_a_date_falls_back_on_its_stamp():
    goal = ShiftGoal(Gear.P, False)
    out = feed(goal, [(State.SHIFTING, Gear.NOT_P, Gear.P, 10.0, 0.0), (State.READY, Gear.P, Gear.P, 10.11, 0.0)])
    assert out.success and abs(out.duration_s - 0.11) < 1e-9


def test_statuses_from_before_the_goal_taken_late_neither_start_nor_end_it():
    """A reader with a backlog takes, after the goal, statuses sent before it: the last shift to
    not-P, and a fault reset since; the goal's own shift then times it."""
    goal = ShiftGoal(Gear.NOT_P, False, sent_after_s=9.0)
    assert feed(goal, [(State.SHIFTING, Gear.P, Gear.NOT_P, 7.0, 7.0), (State.FAULT, U, Gear.NOT_P, 7.5, 7.5),
                       (State.READY, Gear.NOT_P, Gear.NOT_P, 8.0, 8.0)]) is None
    out = feed(goal, [(State.SHIFTING, Gear.P, Gear.NOT_P, 10.0, 10.0), (State.READY, Gear.NOT_P, Gear.NOT_P, 10.141, 10.141)])
    assert out.success and abs(out.duration_s - 0.141) < 1e-9
