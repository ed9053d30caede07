"""The real plant's path, without hardware: controller and selector (unchanged) against the
``rig`` node, talking over a pseudo-terminal to the MCU emulator, which runs the firmware's C
code in real time. One stack for the module; the tests run in order on it, each leaving it
READY."""
import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import time
import warnings

import pytest
import rclpy
from parkact_plant import rig_protocol as proto
from parkact_msgs.action import Shift
from parkact_msgs.msg import ActuatorStatus, RigState
from rclpy.action import ActionClient
from std_srvs.srv import Trigger

from parkact_bringup.stack import Stack, executable
from parkact_common.codes import FaultBit, Gear, State
from parkact_common.config import config_path
from parkact_controller.params import load_controller_params
from parkact_ros.qos import STATUS_QOS
from ros_util import HELD_MISSED_FRAC, exits_report, past_one_stall, refused_goal_result, require_real_time, shift_past_one_stall, spin_until, start_stack

CTL = load_controller_params()
TARGET = {Gear.NOT_P: CTL.not_p_m, Gear.P: CTL.p_m}
BRAKE_S = 0.1                   # config/rig.yaml brake_ms


class Emulator:
    def __init__(self, tmp_path, *args):
        self.link = tmp_path / "rig-link"
        self.log = tmp_path / "emulator.log"
        self.figures = tmp_path / "emulator.json"
        self.proc = subprocess.Popen([sys.executable, "-m", "parkact_plant.mcu_emulator", "--pty", str(self.link),
                                      "--figures", str(self.figures), *args], stdin=subprocess.PIPE,
                                     stdout=open(self.log, "w"), stderr=subprocess.STDOUT, text=True,
                                     start_new_session=True)
        deadline = time.monotonic() + 30
        while not self.link.exists():
            assert self.proc.poll() is None and time.monotonic() < deadline, self.log.read_text()
            time.sleep(0.05)

    def send(self, line: str) -> None:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def trace(self) -> list[tuple[float, str]]:
        return [(float(m.group(1)), m.group(2)) for m in re.finditer(r"^t=([0-9.]+) s: (.*)$",
                                                                      self.log.read_text(), re.M)]

    def stop(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
        self.proc.wait(10)

    def ticks_now(self) -> dict:
        """The MCU's tick figures so far (``Deadlines.figures``: ``ticks``, ``missed``, ...),
        written by the emulator when asked."""
        def written():
            return self.log.read_text().count("figures written")
        before = written()
        self.send("figures")
        deadline = time.monotonic() + 10
        while written() == before:
            assert self.proc.poll() is None and time.monotonic() < deadline, self.log.read_text()[-2000:]
            time.sleep(0.02)
        return json.loads(self.figures.read_text())["ticks"]

    def lost_periods(self) -> int:
        """After :meth:`stop`: the MCU periods the emulator slept through (descheduled past its
        catch-up limit, its physics stood still while the wall clock ran on)."""
        return int(json.loads(self.figures.read_text())["ticks"].get("lost", 0))


class Probe:
    def __init__(self):
        self.node = rclpy.create_node("rig_probe")
        self.status = None
        self.rig = None
        self.node.create_subscription(ActuatorStatus, "/parkact/status", lambda m: setattr(self, "status", m),
                                      STATUS_QOS)
        self.node.create_subscription(RigState, "/parkact/rig/state", lambda m: setattr(self, "rig", m), 1)
        self.rig_pace = []            # (stamp_s, mcu_time_us) of every rig state
        self.node.create_subscription(RigState, "/parkact/rig/state", self._on_rig_pace, 100)
        self.shift = ActionClient(self.node, Shift, "/parkact/shift")
        self.reset = self.node.create_client(Trigger, "/parkact/controller/reset")

    def _on_rig_pace(self, m):
        if m.link_up:
            self.rig_pace = self.rig_pace[-4999:] + [(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                                                     m.mcu_time_us)]

    def spin_until(self, cond, timeout_s=10.0):
        return spin_until(self.node, cond, timeout_s)

    def ready_in(self, gear) -> bool:
        s = self.status
        return s is not None and s.state == State.READY and s.gear == gear

    def goal(self, gear, timeout_s=5.0):
        deadline = time.monotonic() + timeout_s
        while True:
            fut = self.shift.send_goal_async(Shift.Goal(gear=gear))
            rclpy.spin_until_future_complete(self.node, fut, timeout_sec=10)
            if fut.result() is not None and fut.result().accepted or time.monotonic() > deadline:
                return fut.result()
            self.spin_until(lambda: False, 0.05)

    def shift_to(self, gear):
        handle = self.goal(gear)
        assert handle is not None
        if not handle.accepted:
            return refused_goal_result(self.status, gear)
        res = handle.get_result_async()
        rclpy.spin_until_future_complete(self.node, res, timeout_sec=30)
        return res.result().result

    def make_ready(self):
        """READY again whatever an earlier test left (a latched fault is reset)."""
        if self.status is not None and self.status.state in (State.FAULT, State.EMERGENCY):
            self.reset_controller()
        assert self.spin_until(lambda: self.status is not None and self.status.state == State.READY, 10), self.status
        if self.status.gear != Gear.P:
            assert self.shift_to(Gear.P).success

    def reset_controller(self):
        assert self.reset.wait_for_service(timeout_sec=10)
        fut = self.reset.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(self.node, fut, timeout_sec=10)
        return fut.result()


# (these two start stacks of their own: before the module's stack exists, never beside it)
def _sim_on_rig(tmp_path, record: bool = False, refuse: bool = False):
    """``parkact sim --scenario shift_cycle --rig`` over a fresh emulator (``record``: with
    ``--record``); with ``refuse``, then the demo, which must be refused. Returns (run, refused or
    None, its JSON summary with ``emulator_lost_periods`` added)."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    emu = Emulator(tmp_path)
    refused = None
    try:
        out = subprocess.run([sys.executable, "-m", "parkact_cli.main", "sim", "--scenario", "shift_cycle", "--rig",
                              str(emu.link), "--json", "--quiet",
                              *(["--record", str(tmp_path / "run.mcap")] if record else [])],
                             capture_output=True, text=True, timeout=180)
        if refuse:
            refused = subprocess.run([sys.executable, "-m", "parkact_cli.main", "sim", "--scenario", "demo", "--rig",
                                      str(emu.link)], capture_output=True, text=True, timeout=60)
    finally:
        emu.stop()
    import json
    # (a run that latched a fault it did not inject exits 1, its summary printed all the same)
    try:
        res = json.loads(out.stdout.strip().splitlines()[-1]) if out.returncode in (0, 1) and out.stdout.strip() else None
    except json.JSONDecodeError:
        res = None
    # (a string: pytest shows it whole, where a tuple's repr is cut to its first 240 characters,
    # and CI at 2e33797 kept only the start of the command's first line)
    assert res is not None, (f"exit code {out.returncode}\n--- stdout (tail) ---\n{out.stdout[-3000:]}\n"
                             f"--- stderr (head) ---\n{out.stderr[:4000]}")
    # exit 1 exactly when the run latched a fault of its own
    assert out.returncode == (1 if res["unprovoked_faults"] else 0), out.stdout + out.stderr
    res["emulator_lost_periods"] = emu.lost_periods()
    return out, refused, res


def test_parkact_sim_runs_a_scenario_on_the_rig(tmp_path):
    """``parkact sim --rig``: the scenario's requests handed over before the plant starts, each
    taken on its stamp (t = 0 is the plant's activation, config/runner.yaml), the summary from its measurements (no ground truth); a scenario with plant faults is refused.
    A run whose only fault is a stall (a process of this 2-core VM descheduled past the 50 ms
    measurement timeout, as it must latch on a car) is run once more (shift_past_one_stall's rule).
    The shifts are judged on a run without ``--record``: on 2 cores the rig node, the controller
    and the emulator under SCHED_FIFO leave a recorder too little, and beside one the fresh-clone
    suite saw two stalls in a row; the recorded run (the README's command) is checked for what it
    wrote."""
    require_real_time()
    tries, refused = [], []

    def attempt():
        tries.append(tmp_path / f"try{len(tries) + 1}")
        run = _sim_on_rig(tries[-1], refuse=not refused)
        if run[1] is not None:
            refused.append(run[1])
        return run

    def in_gear(phases):
        return (abs(phases[-2]["final_cable_m"] - TARGET[Gear.NOT_P]) < 0.2e-3
                and abs(phases[-1]["final_cable_m"] - TARGET[Gear.P]) < 0.5e-3)

    def stall_of(run):
        if any("MEASUREMENT_TIMEOUT" in p["faults"] for p in run[2]["phases"]):
            return "MEASUREMENT_TIMEOUT"
        # an emulator that slept through periods ran its physics behind the wall clock: a 0.4 s
        # phase then holds less than 0.4 s of motion (CI at ca49d10: 0.66 mm short of not-P)
        lost = run[2]["emulator_lost_periods"]
        return None if in_gear(run[2]["phases"]) or not lost else f"emulator lost {lost} periods"
    (out, _, res), stalls = past_one_stall(attempt, stall_of)
    phases = res["phases"]
    second = stall_of((out, None, res)) if stalls else None
    if second is not None and second.startswith("emulator lost"):
        # the rig's own tick counter says its physics fell behind the wall clock in both runs (a
        # suite beside a real-time stack: 222, then 80 periods lost, a floor measured just after
        # holding): the machine's doing, counted by the rig itself, and what it cost the shift
        # cannot be told apart from what the stack did
        pytest.skip(f"the rig emulator lost periods in two runs in a row ({stalls[0]}; {second}): "
                    "this machine could not hold the rig's 1 kHz now")
    # the last two shifts (not-P at 2.0 s, P at 2.4 s) end in their gear, measured by the rig's pot
    # (every phase and the runner's log: a run off target with no period lost, once in a
    # fresh-clone suite at 529068f, kept only the last two phases to say why)
    assert in_gear(phases), (json.dumps(phases, default=str, indent=1)
                             + f"\n--- stderr (tail) ---\n{out.stderr[-3000:]}")
    assert all(p["faults"] == "none" for p in phases), phases
    # a request handed over early is only scheduled by the selector; where the row heard what the
    # controller did at its time (its status topic keeps 10: a busy runner may miss one), it is
    # what the cable did
    for p in phases:
        said = p.get("decision", "").partition("at its time the controller: ")[2]
        if said and abs(p["final_cable_m"] - TARGET[Gear.NOT_P]) < 0.2e-3:
            assert said.startswith("shifting to NOT_P"), p
    assert refused[0].returncode == 2 and "injects plant faults" in refused[0].stderr
    # recorded (the README's command): the link's state beside the loop's topics, no ground truth
    from parkact_bag.reader import read_bag
    from rclpy.serialization import deserialize_message
    recorded = []

    def attempt_recorded():
        recorded.append(tmp_path / f"recorded{len(recorded) + 1}")
        return _sim_on_rig(recorded[-1], record=True)
    past_one_stall(attempt_recorded, stall_of)
    bag = read_bag(recorded[-1] / "run.mcap")
    from parkact_bag.losses import METADATA_NAME, from_metadata
    losses = from_metadata(bag.metadata.get(METADATA_NAME, {}))
    commands = losses["/parkact/motor_command"]
    assert not bag.recovered and len(bag.of("/parkact/rig/state")) > 200, bag.note
    assert commands["samples"] == len(bag.of("/parkact/motor_command")), commands
    # every command the rig passed to its MCU while recorded (the MCU's command sequence, in the
    # same file) is in the file or counted lost in it: beside the three SCHED_FIFO processes a
    # recorder on 2 cores may lose many (CI at c8c1e3c: 892 written), never silently. (Not the
    # scenario's 2 800 periods: a starved controller steps on the newest sample only, and beside a
    # real-time stack the rig got 950 commands in 7 s, 895 of them recorded and 164 reported lost)
    seqs = [deserialize_message(m.data, RigState).last_command_seq for m in bag.of("/parkact/rig/state")]
    forwarded = sum((b - a) % 65536 for a, b in zip(seqs, seqs[1:]))
    assert forwarded > 200, seqs[:5]
    counted = commands["samples"] + commands["middleware_lost"] + commands["missing_by_stamp"]
    assert counted >= forwarded, (forwarded, losses)
    assert "/parkact/plant/state" not in bag.topics


def test_a_version_mismatch_fails_configure_naming_both(tmp_path):
    emu = Emulator(tmp_path, "--report-version", "7")
    try:
        out = subprocess.run([str(executable("parkact_plant", "rig")), "--ros-args", "--params-file",
                              str(config_path("rig.yaml")), "-p", f"port:={emu.link}"],
                             capture_output=True, text=True, timeout=60)
    finally:
        emu.stop()
    assert out.returncode == 2, out.stdout + out.stderr
    assert f"version 7, this host version {proto.PROTOCOL_VERSION}" in out.stderr, out.stderr


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    require_real_time()
    tmp = tmp_path_factory.mktemp("rig")
    emu = Emulator(tmp)
    rclpy.init()
    st = Stack(timing="realtime", log_dir=tmp, rig_port=str(emu.link))
    probe = Probe()
    try:
        start_stack(st, probe.node)
        assert probe.spin_until(lambda: probe.ready_in(Gear.P), 30), (st.logs(), emu.log.read_text())
        assert probe.shift.wait_for_server(timeout_sec=10)
        yield emu, st, probe
    finally:
        probe.node.destroy_node()
        codes = st.stop()
        rclpy.try_shutdown()
        emu.stop()
    assert all(c == 0 for c in codes.values()), exits_report(codes, st)


def _check_shift(probe, gear, st, emu):
    """A shift to ``gear`` (and its retries) as specified; one that is not is judged by the
    MCU's tick figures over it: the emulator, the board's stand-in, missing more than 1 % of its
    periods (a board misses none) is the machine's, and skips. Beside a real-time stack, with
    the floor held at the module's start, the emulator missed 853 of 10978 ticks and shifts
    ended in an overcurrent or short of not-P after MCU watchdog trips."""
    with judged_by_the_mcus_ticks(emu, f"the shift to {gear.name}"):
        _shift_as_specified(probe, gear, st)


@contextlib.contextmanager
def judged_by_the_mcus_ticks(emu, what: str):
    """An assertion that fails inside is the machine's, and skips, when the emulator missed more
    than 1 % of its ticks meanwhile (beside a real-time stack the normal-priority probe, starved,
    then waited 10 s in vain for READY after a reset)."""
    before = emu.ticks_now()
    try:
        yield
    except AssertionError as exc:
        after = emu.ticks_now()
        if after["ticks"] >= before.get("ticks", 0):       # (the same session of ticks)
            after = {k: after[k] - before.get(k, 0) for k in ("ticks", "missed")}
        if after["missed"] > HELD_MISSED_FRAC * after["ticks"]:
            pytest.skip(f"this machine did not hold the MCU's 1 kHz during {what}: the emulator missed "
                        f"{after['missed']} of {after['ticks']} ticks; {exc}")
        raise


def _make_ready(probe, emu):
    """``probe.make_ready()``, judged by the MCU's ticks as a shift is."""
    with judged_by_the_mcus_ticks(emu, "making the stack ready"):
        probe.make_ready()


def _shift_as_specified(probe, gear, st):
    def reset():
        probe.reset_controller()
        assert probe.spin_until(lambda: probe.status is not None and probe.status.state == State.READY, 10)

    def shift(to):
        r, stalls = shift_past_one_stall(lambda: probe.shift_to(to), reset)
        assert r.success, (r.message, stalls, st.logs()["controller"][-2000:])
        assert r.gear == to and abs(r.position - TARGET[to]) < 0.5e-3, r
        return r, stalls

    # against the simulated real-time plant: 141-145 ms to not-P, 107-112 ms back (a retry
    # starts where the stall left the runner)
    r, stalls = shift(gear)
    if r.duration >= 0.3 and not stalls:
        # the emulator's clock slips past 5 ticks of lateness (as a board's would not): a shift
        # through a deschedule shorter than the controller's timeout took 0.388 s on a loaded
        # fresh clone. Once more, from the other gear: a slow plant is slow both times
        warnings.warn(f"the shift to {gear.name} took {r.duration:.3f} s of wall time: once more")
        shift(Gear.P if gear == Gear.NOT_P else Gear.NOT_P)
        r, stalls = shift(gear)
    assert r.duration < 0.3 and (stalls or r.duration > 0.08), (r.duration, stalls)


def test_spring_loads_and_shifts_through_the_rig(rig):
    emu, st, probe = rig
    for gear in (Gear.NOT_P, Gear.P, Gear.NOT_P, Gear.P):
        _check_shift(probe, gear, st, emu)
    assert probe.spin_until(lambda: probe.rig is not None and probe.rig.link_up)
    r = probe.rig
    assert r.lost_frames == 0 and r.crc_errors == 0 and r.mcu_resets == 0, r
    assert 0.0 < r.round_trip < 5e-3, r.round_trip
    assert "configured: period 1000 us" in emu.log.read_text()


def test_one_percent_corrupted_bytes_are_refused_counted_and_control_holds(rig):
    emu, st, probe = rig
    _make_ready(probe, emu)
    before = probe.rig.crc_errors
    emu.send("corrupt 0.01")
    try:
        for gear in (Gear.NOT_P, Gear.P):
            _check_shift(probe, gear, st, emu)
    finally:
        emu.send("corrupt 0")
    assert probe.spin_until(lambda: probe.rig.crc_errors > before + 50), probe.rig
    assert probe.spin_until(lambda: probe.ready_in(Gear.P))


def test_a_burst_of_garbage_crashes_nothing_and_moves_nothing(rig):
    emu, st, probe = rig
    _make_ready(probe, emu)
    assert probe.spin_until(lambda: probe.ready_in(Gear.P))
    x0, bad0 = probe.status.position, probe.rig.crc_errors
    emu.send("garbage 20000")
    probe.spin_until(lambda: False, 1.0)
    assert probe.rig.crc_errors > bad0 and probe.rig.link_up
    assert abs(probe.status.position - x0) < 50e-6
    st.check_alive()
    if probe.status.state != State.READY:            # a sample lost to the burst may time the controller out
        probe.reset_controller()
    assert probe.spin_until(lambda: probe.ready_in(Gear.P))


def test_an_mcu_reset_is_noticed_reported_and_reconfigured(rig):
    emu, st, probe = rig
    _make_ready(probe, emu)
    resets, seq = probe.rig.mcu_resets, probe.rig.sample_seq
    emu.send("reset")
    assert probe.spin_until(lambda: probe.rig.mcu_resets == resets + 1 and probe.rig.link_up, 5), probe.rig
    assert probe.spin_until(lambda: probe.rig.sample_seq > 100 and probe.rig.sample_seq < seq, 5)   # a new session
    assert "the MCU reset itself" in st.logs()["plant"] and "MCU reconfigured" in st.logs()["plant"]
    if probe.status.state != State.READY:
        assert probe.reset_controller().success
    assert probe.spin_until(lambda: probe.ready_in(Gear.P))
    probe.rig_pace = []
    _check_shift(probe, Gear.NOT_P, st, emu)
    _check_shift(probe, Gear.P, st, emu)
    # the new session's samples are stamped at the MCU's pace (its clock mapped onto the host's
    # from the least delayed sample of its first read: from the oldest, after a backlog, the
    # stamps ran at 70 % of the MCU's time and a shift to P took 63 ms)
    (s0, u0), (s1, u1) = probe.rig_pace[0], probe.rig_pace[-1]
    assert u1 > u0 and abs((s1 - s0) / ((u1 - u0) * 1e-6) - 1.0) < 0.05, probe.rig_pace[:3] + probe.rig_pace[-3:]


def test_unplugged_mid_shift_the_watchdogs_act_and_replugged_it_shifts_again(rig):
    emu, st, probe = rig
    _make_ready(probe, emu)
    assert probe.spin_until(lambda: probe.ready_in(Gear.P))
    handle = probe.goal(Gear.NOT_P)
    assert handle.accepted
    assert probe.spin_until(lambda: probe.status.state == State.SHIFTING and probe.status.position > 3e-3, 5)
    emu.send("unplug")
    # the controller's measurement watchdog latches; the MCU's own watchdog brakes, then opens
    assert probe.spin_until(lambda: probe.status.state == State.FAULT
                            and probe.status.faults & FaultBit.MEASUREMENT_TIMEOUT, 5), probe.status
    probe.spin_until(lambda: False, 0.5)
    trace = emu.trace()
    t_unplug = next(t for t, what in trace if what == "unplugged")
    t_brake = next(t for t, what in trace if t >= t_unplug and what.startswith("watchdog: no command"))
    t_open = next(t for t, what in trace if t >= t_brake and what == "bridge brake -> open")
    assert t_brake - t_unplug < 0.05, trace                  # watchdog_ms 20 (+ a period)
    assert abs((t_open - t_brake) - BRAKE_S) < 0.01, trace
    emu.send("replug")
    assert probe.spin_until(lambda: probe.rig.link_up and "rig link back" in st.logs()["plant"], 10), \
        st.logs()["plant"][-1500:]
    assert probe.reset_controller().success
    assert probe.spin_until(lambda: probe.status.state == State.READY, 10), probe.status
    gear = Gear.P if probe.ready_in(Gear.NOT_P) else Gear.NOT_P
    if probe.status.gear not in (Gear.P, Gear.NOT_P):
        gear = Gear.P
    _check_shift(probe, gear, st, emu)
    if gear != Gear.P:
        _check_shift(probe, Gear.P, st, emu)


def test_rig_calibrate_records_the_pots_counts_where_the_runner_is(rig, tmp_path):
    import yaml
    emu, st, probe = rig
    _make_ready(probe, emu)
    assert probe.spin_until(lambda: probe.ready_in(Gear.P))
    # the counts the probe sees while the command averages its own: the runner may still settle
    # after READY (an instantaneous count taken before was 3.5 counts, 25 um, off the average
    # once in a fresh-clone CI), so the average must lie within what the pot read meanwhile
    seen = []
    probe.node.create_subscription(RigState, "/parkact/rig/state",
                                   lambda m: seen.append(m.pot_counts) if m.link_up else None, 1000)
    assert probe.spin_until(lambda: len(seen) > 10)
    out = tmp_path / "cal.yaml"
    run = subprocess.Popen([sys.executable, "-m", "parkact_cli.main", "rig", "calibrate", "--at", "low", "--out", str(out)],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    probe.spin_until(lambda: run.poll() is not None, 60)
    output = run.communicate(timeout=10)[0]
    probe.spin_until(lambda: False, 0.1)
    assert run.returncode == 0, output
    pot = yaml.safe_load(out.read_text())["rig"]["ros__parameters"]["calibration"]["pot"]
    assert min(seen) <= pot["low_counts"] <= max(seen) and pot["high_counts"] == 4095, (pot, min(seen), max(seen))


@pytest.mark.skipif(not os.environ.get("PARKACT_RIG_PORT"), reason="no rig attached (set PARKACT_RIG_PORT to its "
                    "serial device to run this against the real MCU)")
def test_a_real_rig_shakes_hands():
    from parkact_plant.rig_link import RigLink, parse_rig_params
    from parkact_common.params_io import load_params
    p = parse_rig_params(load_params([config_path("rig.yaml")], "rig", {"control_period_s": 1e-3}))
    link = RigLink(os.environ["PARKACT_RIG_PORT"], p.baud)
    link.open()
    try:
        assert link.handshake(p.mcu_config, p.handshake_timeout_s).version == 1
    finally:
        link.close()
