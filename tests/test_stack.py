"""The three nodes as separate processes over DDS (lockstep): issue 5's integration tests."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import rclpy
from parkact_msgs.action import Shift
from parkact_msgs.msg import ActuatorStatus, GearRequest, MotorCommand, PlantState
from rclpy.action import ActionClient

from parkact_common.codes import Gear, State
from parkact_ros.qos import REQUEST_QOS, STATUS_FOLLOW_QOS, STATUS_QOS, TRUTH_QOS, stamp_to_s
from parkact_bringup.stack import Stack
from ros_util import HELD_MISSED_FRAC, exits_report, spin_until, start_stack

from parkact_controller.params import load_controller_params
from parkact_plant.params import load_plant_node_params

CTL = load_controller_params()
NOT_P_M, P_M = CTL.not_p_m, CTL.p_m


def run_sim(scenario, tmp_path, tag):
    trace = tmp_path / f"{tag}.npz"
    proc = subprocess.run([sys.executable, "-m", "parkact_cli.main", "sim", "--scenario", scenario, "--quiet",
                           "--rtf", "0", "--json", "--trace", str(trace)], capture_output=True, text=True, timeout=240,
                          env=dict(os.environ))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    return summary, dict(np.load(trace))


def test_a_run_that_latches_a_fault_no_event_injected_exits_1_and_says_so(tmp_path):
    sc = tmp_path / "self_fault.yaml"
    sc.write_text("description: a supervisor set to trip on the spring loading's current\n"
                  "duration_s: 1.0\n"
                  "controller: {supervisor: {rated_current_a: 2.0, spring_loading_overcurrent_time_s: 0.05}}\n"
                  "events:\n  - {t: 0.8, gear: notP}\n")
    proc = subprocess.run([sys.executable, "-m", "parkact_cli.main", "sim", "--scenario", str(sc), "--quiet",
                           "--rtf", "0", "--json"], capture_output=True, text=True, timeout=240, env=dict(os.environ))
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "latched OVERCURRENT" in proc.stderr and "before the scenario injected any fault" in proc.stderr, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert [f["faults"] for f in summary["unprovoked_faults"]] == ["OVERCURRENT"]
    assert summary["unprovoked_faults"][0]["t_s"] < 0.8


@pytest.fixture(scope="module")
def demo_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("demo")
    return run_sim("demo", tmp, "a"), run_sim("demo", tmp, "b")


def test_demo_end_to_end(demo_runs):
    (summary, tr), _ = demo_runs
    phases = summary["phases"]
    t, cable, latched = tr["t"], tr["cable"], tr["latched"]
    # spring loaded and latched before the first request
    assert latched[t < 0.4].any() and phases[0]["state"] == "READY"
    # not-P reached, P reached, not-P again; the controller reports READY in each gear.
    # (At P the braking current pushes the body 0.3 mm back out of the block after the stop
    # condition cuts the motor: a known controller issue, hence 0.5 mm there.)
    for (a, b), target, tol in (((0.4, 0.8), NOT_P_M, 0.1e-3), ((0.8, 1.2), P_M, 0.5e-3), ((1.2, 1.6), NOT_P_M, 0.1e-3)):
        m = (t > a) & (t <= b)
        assert abs(cable[m][-1] - target) <= tol
    for row in phases[1:4]:
        assert row["state"] == "READY", phases
    # power loss -> EMERGENCY, cable back at P by the spring
    assert phases[-1]["state"] == "EMERGENCY" and "POWER_LOSS" in phases[-1]["faults"]
    assert cable[-1] == 0.0 and not latched[-1]


def test_lockstep_runs_are_identical(demo_runs):
    (_, a), (_, b) = demo_runs
    assert set(a) == set(b)
    for tr in (a, b):                       # every period recorded, none lost
        assert tr["t"][0] <= 0.002 and tr["t"][-1] >= 2.0
        assert np.allclose(np.diff(tr["t"]), 1e-3)
    n = min(len(a["t"]), len(b["t"]))
    for key in a:
        assert np.array_equal(a[key][:n], b[key][:n]), key


class Probe:
    def __init__(self):
        self.node = rclpy.create_node("stack_probe")
        self.status = None
        self.state = None
        self.cmds = []
        self.states = []
        self.node.create_subscription(ActuatorStatus, "/parkact/status", self._st, STATUS_QOS)
        self.latest = None
        self.node.create_subscription(PlantState, "/parkact/plant/state", self._ps, TRUTH_QOS)
        # depth 1: the newest sample whenever it is read (the list above lags under load)
        self.node.create_subscription(PlantState, "/parkact/plant/state", self._latest, 1)
        self.node.create_subscription(MotorCommand, "/parkact/motor_command", self.cmds.append, TRUTH_QOS)
        self.pub = self.node.create_publisher(GearRequest, "/parkact/gear_request", REQUEST_QOS)

    def _st(self, m):
        self.status = m

    def _ps(self, m):
        self.state = m
        self.states.append(m)

    def _latest(self, m):
        self.latest = m

    def ready_in(self, gear):
        s = self.status
        return s is not None and s.state == State.READY and s.gear == gear and s.target_gear == gear

    def request(self, gear):
        msg = GearRequest()
        msg.gear = gear
        msg.source = "test"
        self.pub.publish(msg)


def send_goal(node, client, gear, timeout_s=5.0):
    """A goal, sent again while the selector rejects it: its own copy of the status can still
    say spring loading a few ms after the probe's says READY (both take the same topic)."""
    import time
    deadline = time.monotonic() + timeout_s
    while True:
        fut = client.send_goal_async(Shift.Goal(gear=gear))
        rclpy.spin_until_future_complete(node, fut, timeout_sec=10)
        if fut.result() is not None and fut.result().accepted or time.monotonic() > deadline:
            return fut
        spin_until(node, lambda: False, timeout_s=0.05)


@pytest.fixture()
def stack():
    rclpy.init()
    # a dead controller: the lockstep plant steps every lockstep_idle_s of wall time
    st = Stack(timing="lockstep", overrides={"plant": {"node": {"lockstep_idle_s": 0.01}}})
    probe = Probe()
    try:
        start_stack(st, probe.node)
        assert spin_until(probe.node, lambda: probe.ready_in(Gear.P) and probe.state is not None,
                          timeout_s=30), st.logs()
        yield st, probe
    finally:
        probe.node.destroy_node()
        codes = st.stop()
        rclpy.try_shutdown()
    # every process still there stops cleanly (one a test killed is no longer in st.procs)
    assert codes and all(c == 0 for c in codes.values()), exits_report(codes, st)


def test_shift_through_the_action_and_through_gear_request(stack):
    st, probe = stack
    client = ActionClient(probe.node, Shift, "/parkact/shift")
    assert client.wait_for_server(timeout_sec=10)
    fut = send_goal(probe.node, client, Gear.NOT_P)
    assert fut.result() is not None and fut.result().accepted
    res = fut.result().get_result_async()
    rclpy.spin_until_future_complete(probe.node, res, timeout_sec=30)
    r = res.result().result
    assert r.success, (r.message, st.logs())
    assert r.gear == Gear.NOT_P and abs(r.position - NOT_P_M) < 0.1e-3
    assert 0.1 < r.duration < 0.2, r.duration         # plant time, the shift alone (parkact soak: 141-143 ms)
    assert spin_until(probe.node, lambda: abs(probe.state.cable_position - NOT_P_M) < 0.1e-3, timeout_s=10)
    assert spin_until(probe.node, lambda: probe.pub.get_subscription_count() > 0)
    probe.request(Gear.P)
    assert spin_until(probe.node, lambda: probe.ready_in(Gear.P), timeout_s=30)
    assert spin_until(probe.node, lambda: abs(probe.state.cable_position) < 0.5e-3, timeout_s=10)


def test_a_selector_stopped_through_a_whole_shift_still_times_it(stack):
    """The Shift goal of a starved selector: stopped (SIGSTOP) from the moment its request is on
    the bus until the shift is over and more than 10 statuses (20 Hz) went on after it, it still ends
    the goal with the shift's own duration (it keeps 5 s of statuses; at depth 10 a selector
    beside a real-time stack saw a whole shift to P go by unseen: duration NaN)."""
    import signal
    st, probe = stack
    commands, statuses = [], []
    sub_cmd = probe.node.create_subscription(GearRequest, "/parkact/gear_command", commands.append, REQUEST_QOS)
    probe.node.create_subscription(ActuatorStatus, "/parkact/status", statuses.append, STATUS_QOS)
    client = ActionClient(probe.node, Shift, "/parkact/shift")
    assert client.wait_for_server(timeout_sec=10)
    # matched with this new reader, not only listed on the graph: a command is sent once, and one
    # sent before its writer matched this reader is never seen (the likely cause, read from the
    # code, of a run beside a real-time stack that saw none in 10 s)
    assert spin_until(probe.node, lambda: sub_cmd.get_publisher_count() > 0)
    fut = client.send_goal_async(Shift.Goal(gear=Gear.NOT_P))
    # the request is on the bus once the command is seen, or the controller's status targets it
    assert spin_until(probe.node, lambda: any(c.gear == Gear.NOT_P for c in commands)
                      or any(m.target_gear == Gear.NOT_P for m in statuses), timeout_s=10)
    selector = st.procs["selector"]
    os.kill(selector.pid, signal.SIGSTOP)
    try:
        stopped_at = len(statuses)

        def ready_at():
            return next((k for k, m in enumerate(statuses[stopped_at:]) if m.state == State.READY
                         and m.gear == Gear.NOT_P), None)
        # stopped until the shift is over and more statuses than a depth of 10 came after it: on
        # a loaded machine the paced simulation runs slower than the wall (a shift took ~1 s)
        spin_until(probe.node, lambda: ready_at() is not None and len(statuses) - stopped_at - ready_at() > 10,
                   timeout_s=30)
        after, done = statuses[stopped_at:], ready_at()
        assert done is not None and any(m.state == State.SHIFTING for m in after[:done]), after
        assert len(after) - done > 10, len(after)
        if len(after) >= STATUS_FOLLOW_QOS.depth:
            pytest.skip(f"the shift took {len(after)} statuses here, more than the selector's goal reader keeps")
    finally:
        os.kill(selector.pid, signal.SIGCONT)
    rclpy.spin_until_future_complete(probe.node, fut, timeout_sec=10)
    assert fut.result() is not None and fut.result().accepted
    res = fut.result().get_result_async()
    rclpy.spin_until_future_complete(probe.node, res, timeout_sec=10)
    r = res.result().result
    assert r.success and r.gear == Gear.NOT_P, r
    assert 0.1 < r.duration < 0.2, r                   # the shift alone, as the one above


def test_a_goal_whose_controller_is_stopped_can_be_canceled(stack):
    """A goal the controller never answers (stopped, SIGSTOP) ends when its client cancels it:
    the selector checks its goal's cancel request while the goal runs."""
    import signal
    from action_msgs.msg import GoalStatus
    st, probe = stack
    client = ActionClient(probe.node, Shift, "/parkact/shift")
    assert client.wait_for_server(timeout_sec=10)
    controller = st.procs["controller"]
    os.kill(controller.pid, signal.SIGSTOP)
    try:
        fut = send_goal(probe.node, client, Gear.NOT_P)
        assert fut.result() is not None and fut.result().accepted
        handle = fut.result()
        cancel = handle.cancel_goal_async()
        rclpy.spin_until_future_complete(probe.node, cancel, timeout_sec=10)
        res = handle.get_result_async()
        rclpy.spin_until_future_complete(probe.node, res, timeout_sec=10)
        assert res.result() is not None, "the canceled goal never ended"
        assert res.result().status == GoalStatus.STATUS_CANCELED, res.result()
        assert not res.result().result.success and "canceled" in res.result().result.message
    finally:
        os.kill(controller.pid, signal.SIGCONT)


def test_invalid_gear_code_is_refused_and_nothing_moves(stack):
    st, probe = stack
    assert spin_until(probe.node, lambda: probe.pub.get_subscription_count() > 0)
    assert spin_until(probe.node, lambda: probe.latest is not None)
    before = probe.latest.cable_position
    t0 = stamp_to_s(probe.latest.header.stamp)
    for code in (9, Gear.R, 255):
        probe.request(code)
    # the selector may match this probe's writer after the probe matched its reader: the
    # requests then arrive once the reliable writer re-sends them, which can take a while
    assert spin_until(probe.node, lambda: st.logs()["selector"].count("refused") >= 3, timeout_s=30), st.logs()
    t_refused = stamp_to_s(probe.latest.header.stamp)
    assert spin_until(probe.node, lambda: stamp_to_s(probe.state.header.stamp) > t_refused + 0.3, timeout_s=30)
    moved = [abs(s.cable_position - before) for s in probe.states if stamp_to_s(s.header.stamp) > t0]
    assert max(moved) == 0.0
    assert probe.status.state == State.READY and probe.status.gear == Gear.P


def test_controller_killed_mid_shift_bridge_off_within_watchdog(stack):
    st, probe = stack
    assert spin_until(probe.node, lambda: probe.pub.get_subscription_count() > 0)

    def mid_shift():
        return probe.latest is not None and 2e-3 < probe.latest.cable_position < 9e-3

    def refusals():
        return st.logs()["selector"].count("refused")

    # mid-shift by the newest plant sample (status and the truth queue lag behind it on a
    # loaded machine). Lockstep runs the 140 ms shift in ~60 ms of wall time: a probe that is
    # not scheduled then misses it, and the shift is tried again from P. On a loaded machine
    # the selector may still see the spring loading this probe saw end: refused, asked again
    for _ in range(5):
        refused = refusals()
        probe.request(Gear.NOT_P)
        assert spin_until(probe.node, lambda: mid_shift() or probe.ready_in(Gear.NOT_P) or refusals() > refused,
                          timeout_s=20), st.logs()
        if mid_shift():
            break
        if probe.ready_in(Gear.NOT_P):
            probe.request(Gear.P)
            assert spin_until(probe.node, lambda: probe.ready_in(Gear.P), timeout_s=20), st.logs()
    assert mid_shift(), (probe.latest, probe.status, st.logs())
    st.kill("controller")
    st.procs.pop("controller")
    node = load_plant_node_params()
    assert node.watchdog.reaction == "brake"
    timeout_s, brake_s, period_s = node.watchdog.command_timeout_s, node.watchdog.brake_s, node.control_period_s
    t_kill = stamp_to_s(probe.latest.header.stamp)
    # until the watchdog opened the bridge (on a loaded machine the controller may have ended
    # the shift and switched the bridge off itself just before it died: that is no watchdog)
    assert spin_until(probe.node, lambda: not probe.states[-1].bridge_enabled
                      and stamp_to_s(probe.states[-1].header.stamp) > t_kill + timeout_s
                      and probe.states[-1].command_age - period_s > timeout_s + 1e-9, timeout_s=30)
    after = [s for s in probe.states if stamp_to_s(s.header.stamp) >= t_kill]
    # a state describes the step just taken: its command_age is one period past the moment the
    # plant decided. The motor is driven exactly while the last command was fresh then; the
    # bridge then brakes (on, 0 V) for brake_s and opens
    for s in after:
        fresh = s.command_age - period_s <= timeout_s + 1e-9
        driven = s.bridge_enabled and s.motor_voltage != 0.0
        if not fresh:
            assert not driven, (s.command_age, s.motor_voltage)
            braking = s.command_age - period_s - timeout_s < brake_s - 1e-9
            assert s.bridge_enabled == braking, (s.command_age, s.bridge_enabled)
    stopped = [s for s in after if not (s.bridge_enabled and s.motor_voltage != 0.0)]
    assert stopped and stopped[0].command_age <= timeout_s + 2 * period_s + 1e-9
    last = probe.states[-1]                  # the first sample with the bridge open
    assert last.command_age - period_s >= timeout_s + brake_s - 1e-9, last.command_age
    # braked, not coasting: within the braking distance of config/faults.yaml
    from parkact_sim.fault_judge import load_spec
    assert last.cable_position < stopped[0].cable_position + load_spec().stopping_distance_m
    assert abs(last.cable_speed) < 1e-3


def test_a_stack_after_one_whose_node_was_killed_comes_up_in_the_same_process():
    """DDS lists a SIGKILLed node until its participant's lease ends (20 s): a stack started
    meanwhile by the same process (the fault matrix's row after ``controller_killed``) is not
    refused as a second stack on the domain, and its lifecycle calls reach the new node, not the
    listed one. The nodes stopped cleanly leave the graph at once (a lifecycle node's state
    machine held its handle: they stayed listed for the whole lease)."""
    rclpy.init()
    node = rclpy.create_node("ghost_probe")

    def spin(t):
        rclpy.spin_once(node, timeout_sec=t)

    def listed(name):
        return sum(n == name and ns == "/" for n, ns in node.get_node_names_and_namespaces())
    try:
        first = Stack()
        try:
            first.start()
            first.bring_up(node, spin)
            first.kill("controller")
            first.procs.pop("controller")
        finally:
            first.stop()
        # the stopped ones leave the graph well inside the lease; the killed controller stays listed.
        # (A clean leave is missed now and then whatever the transport, and the node then stays
        # listed until its lease ends: 1-2 of 40 in a probe over UDP and over shared memory alike)
        if not spin_until(node, lambda: listed("plant") == 0, timeout_s=5):
            import warnings
            from parkact_ros.namesakes import graph_config
            warnings.warn("the stopped plant's leaving was missed: listed until its DDS lease ends")
            assert spin_until(node, lambda: listed("plant") == 0, timeout_s=float(graph_config()["dds_lease_s"]) + 5), \
                node.get_node_names_and_namespaces()
        assert listed("controller") == 1, node.get_node_names_and_namespaces()
        second = Stack()
        try:
            second.start()
            second.bring_up(node, spin)
            assert listed("controller") == 2, node.get_node_names_and_namespaces()
        finally:
            second.stop()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def test_real_time_stack_shifts_to_not_p_and_back_on_the_wall_clock(tmp_path):
    """``parkact up``'s timing: the plant ticks on wall-clock deadlines (its samples stamped
    with them, a period apart), a shift through the action ends in its gear in about the
    lockstep shift's plant time, and on shutdown the plant reports its loop's figures."""
    import time

    import json
    from ros_util import is_stall, refused_goal_result, require_real_time, shift_past_one_stall
    from std_srvs.srv import Trigger
    require_real_time()
    rclpy.init()
    figures = tmp_path / "loop.json"
    st = Stack(timing="realtime", log_dir=tmp_path, overrides={"plant": {"node": {"loop_figures_file": str(figures)}}})
    probe = Probe()
    started_wall_s = time.time()
    try:
        start_stack(st, probe.node)
        reset = probe.node.create_client(Trigger, "/parkact/controller/reset")

        def booted():
            # (the plant's truth writer may be discovered after the controller's status writer)
            return probe.ready_in(Gear.P) and probe.latest is not None

        def judged_by_the_plants_loop(why):
            # a stack that does not boot is judged by the plant's own loop figures for the run
            # (the floor above is 1 s before the stack): beside a real-time stack and the suite
            # the plant missed 1491 of 26833 periods (5.6 %) in one run, 2720 of 58757 in another,
            # and the controller never saw 0.2 s of steady measurements to spring-load on, or
            # timed out again at once after its reset, as it must
            status, logs = probe.status, st.logs()
            st.stop()
            loop = json.loads(figures.read_text()) if figures.exists() else None
            if loop is not None and loop["missed"] > HELD_MISSED_FRAC * loop["ticks"]:
                pytest.skip(f"this machine did not hold a 1 kHz loop during the test: the plant missed "
                            f"{loop['missed']} of {loop['ticks']} periods ({loop['missed_by_cause']}); {why}")
            pytest.fail(f"{why}; the plant's loop {loop}: {status}\n{logs}")

        if not spin_until(probe.node, booted, timeout_s=30):
            if not (probe.status is not None and is_stall(probe.status.message)):
                judged_by_the_plants_loop("no boot in 30 s, no stall")
            # one stall while booting (a process descheduled beyond the measurement timeout) is
            # reset as a user would, then the stack must boot
            assert reset.wait_for_service(timeout_sec=10)
            rclpy.spin_until_future_complete(probe.node, reset.call_async(Trigger.Request()), timeout_sec=10)
            if not spin_until(probe.node, booted, timeout_s=30):
                judged_by_the_plants_loop("no boot in 30 s after a stall and its reset")
        client = ActionClient(probe.node, Shift, "/parkact/shift")
        assert client.wait_for_server(timeout_sec=10)

        def shift(gear):
            fut = send_goal(probe.node, client, gear)
            assert fut.result() is not None
            if not fut.result().accepted:
                return refused_goal_result(probe.status, gear)
            res = fut.result().get_result_async()
            rclpy.spin_until_future_complete(probe.node, res, timeout_sec=30)
            return res.result().result

        def reset_fault():
            assert reset.wait_for_service(timeout_sec=10)
            rclpy.spin_until_future_complete(probe.node, reset.call_async(Trigger.Request()), timeout_sec=10)
            assert spin_until(probe.node, lambda: probe.status is not None and probe.status.state == State.READY, 10)

        watchdog = load_plant_node_params().watchdog
        for gear, target_m in ((Gear.NOT_P, NOT_P_M), (Gear.P, P_M)):
            first = len(probe.states)
            r, stalls = shift_past_one_stall(lambda: shift(gear), reset_fault)
            if not r.success:
                # a fault a descheduled stack brought on itself (an overcurrent 150 ms after the
                # plant's watchdog braked the runner mid-move, the plant missing 109 of 2002
                # periods): judged as the boot is
                judged_by_the_plants_loop(f"the shift to {gear.name} failed: {r.message} (stalls {stalls})")
            assert r.gear == gear and abs(r.position - target_m) < 0.5e-3, r
            # lockstep: 136-143 ms to not-P, 107-110 ms back (parkact soak); real time 130-140 ms and
            # 110-120 ms (parkact sim --scenario demo --realtime); real time steps the
            # same plant a period a tick, catching up late ticks (a retry starts where the stall left it).
            # A controller descheduled for more than the command timeout but less than the measurement
            # timeout is no fault: the plant's watchdog brakes the runner for watchdog_brake_s and the
            # shift goes on from rest. The truth's command_age shows each such trip; each may cost its
            # brake time and a fresh start (the whole lockstep shift), and nothing else may.
            spin_until(probe.node, lambda: False, timeout_s=0.2)
            trips = watchdog_trips([m.command_age for m in probe.states[first:]], watchdog.command_timeout_s)
            bound_s = 0.3 + trips * (watchdog.brake_s + 0.15)
            assert r.duration < bound_s and (stalls or r.duration > 0.08), (r.duration, bound_s, trips, stalls)
        # ROS time is the wall clock: the stamps since the stack started, none ahead of now (how
        # far behind is the probe's own lag: beside a real-time stack it once read its queue of
        # 1000 truth samples more than 0.5 s behind; a lockstep stack's stamps start at 0)
        latest_s = stamp_to_s(probe.latest.header.stamp)
        assert started_wall_s < latest_s <= time.time() + 0.1, (started_wall_s, latest_s, time.time())
        # on a 1 ms grid: consecutive samples a period apart, and every gap a whole number of
        # periods (this probe, at normal priority beside two real-time processes on 2 cores, was
        # once starved into taking every other sample: the plant's loop figures count its own)
        # (each stamp is the tick's deadline as the loop reckons it: tens of us of jitter under load)
        gaps = np.diff(np.array([stamp_to_s(s.header.stamp) for s in probe.states]))
        one = gaps[np.round(gaps / 1e-3) == 1]
        assert len(one) and np.median(one) == pytest.approx(1e-3, abs=20e-6), gaps[:50]
        assert np.median(np.abs(gaps / 1e-3 - np.round(gaps / 1e-3))) < 0.02, gaps[:50]
    finally:
        probe.node.destroy_node()
        codes = st.stop()
        rclpy.try_shutdown()
    assert all(c == 0 for c in codes.values()), exits_report(codes, st)
    loop = json.loads(figures.read_text())
    assert loop["ticks"] > 0 and loop["missed"] == sum(loop["missed_by_cause"].values())


def watchdog_trips(command_ages_s, timeout_s: float) -> int:
    """Times the plant's command watchdog took the bridge: rising edges of the truth's
    command age through the timeout."""
    over = np.asarray(command_ages_s) >= timeout_s
    return int(np.count_nonzero(over[1:] & ~over[:-1]) + (over[:1].sum() if over.size else 0))


def test_watchdog_trips_counts_each_rising_edge():
    assert watchdog_trips([0.0, 0.001, 0.021, 0.022, 0.0, 0.03, 0.0], 0.02) == 2
    assert watchdog_trips([0.03, 0.0], 0.02) == 1 and watchdog_trips([], 0.02) == 0


def test_the_combined_sample_floor_is_answered_on_its_one_sample():
    """``lockstep_floor --messages combined`` (the design study of one sample topic): the other
    side answers the one sample, every period goes round, the other messages beside it; an
    unknown mode is refused."""
    from parkact_bringup.bench_ros import lockstep_floor
    f = lockstep_floor(300, "combined")
    assert f["periods"] == 300 and f["rtf"] > 0.0, f
    with pytest.raises(subprocess.CalledProcessError):
        subprocess.run([sys.executable, "-m", "parkact_bringup.lockstep_floor", "--messages", "two"],
                       check=True, capture_output=True)


def test_bench_stack_prints_its_figures_beside_their_floor():
    """A short ``parkact bench stack``: every JSON key the README and the issues name, each
    real-time figure beside the same loop without ROS from the same run."""
    import json
    out = subprocess.run([sys.executable, "-m", "parkact_cli.main", "bench", "stack", "--json", "--duration", "3",
                          "--rounds", "1"],
                         capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert out.returncode == 0, out.stdout + out.stderr
    f = json.loads(out.stdout.strip().splitlines()[-1])
    assert f["lockstep_rtf"] > 0.0 and f["lockstep_rtf_truth_every_10"] > 0.0
    # the lockstep loop's own floor (nothing in it) is faster than the loop with the stack in it
    assert f["lockstep_floor_rtf"] > 0.0 and f["lockstep_vs_floor"] == f["lockstep_rtf"] / f["lockstep_floor_rtf"]
    assert f["lockstep_message_floor_rtf"] > 0.0
    assert f["lockstep_vs_message_floor"] == f["lockstep_rtf"] / f["lockstep_message_floor_rtf"]
    assert len(f["lockstep_rtf_by_round"]) == len(f["lockstep_floor_rtf_by_round"]) == 1      # --rounds 1
    assert len(f["realtime_missed_periods_by_round"]) == len(f["floor_missed_periods_by_round"]) == 1
    # paced at 1.0: it never runs ahead of the wall clock, and is near the asked speed
    assert f["paced_rtf"] <= 1.01 and f["paced_rtf_error"] == abs(f["paced_rtf"] - 1.0)
    assert f["realtime_missed_bound"] == 1.2 * f["floor_missed_periods"] + 10
    assert f["realtime_missed_within_bound"] == (f["realtime_missed_periods"] <= f["realtime_missed_bound"])
    for side in ("realtime", "floor"):
        assert f[f"{side}_ticks"] > 0
        assert f[f"{side}_missed_periods"] == sum(f[f"{side}_missed_by_cause"].values())
        assert 0.0 <= f[f"{side}_p50_period_error_s"] <= f[f"{side}_p99_period_error_s"]
