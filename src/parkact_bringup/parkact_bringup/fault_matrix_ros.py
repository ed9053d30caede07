"""The fault x phase matrix over DDS: each row runs the three node processes in lockstep.

Plant faults are scheduled on the plant at their sim time (as a scenario does); process
kills are SIGKILLs of the node's process group once the sim time reaches the phase's fault
time. What the run shows comes from the plant's ground truth (``/parkact/plant/state``) and
the controller's status; :mod:`.fault_matrix` judges it. Rows can run in parallel, each in
a subprocess on a domain id of its own (``parkact faults --jobs N``).
"""
from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from parkact_common.codes import FaultBit, Gear, State, fault_names
from parkact_common.parent import child_env
from parkact_controller.params import load_controller_node_params, load_controller_params
from parkact_plant.params import load_plant_node_params

from parkact_sim.closed_loop import Event
from parkact_sim.fault_judge import (CAN_FAULTS, PLANT_FAULTS, MatrixSpec, Observation, Row, evaluate, fault_events,
                                     load_spec)


def observation(runner, period_s: float) -> Observation:
    tr = runner.trace_array()
    t = tr["t"]
    log = sorted(runner.status_log)
    stamps = np.array([s[0] for s in log]) if log else np.zeros(0)
    states = np.array([s[1] for s in log]) if log else np.zeros(0, int)
    k = np.searchsorted(stamps, t, side="right") - 1
    state = np.where(k >= 0, states[np.clip(k, 0, None)] if len(states) else State.BOOT, State.BOOT)
    st = runner.status
    return Observation(t_s=t, cable_m=tr["cable"],
                       driven=tr["bridge"].astype(bool) & (np.abs(tr["voltage"]) > 1e-9),
                       state=state, final_state=State(st.state), final_faults=FaultBit(st.faults),
                       spring_loaded=bool(st.spring_loaded), period_s=period_s)


def run_stack_case(fault: str, phase: str, spec: MatrixSpec | None = None, overrides: dict | None = None) -> Row:
    """One row with the node processes (rclpy initialised by the caller); ``overrides`` maps a
    node name to nested parameter overrides (e.g. the plant's ``node.watchdog_reaction``)."""
    from parkact_common.params_io import deep_merge
    from parkact_bringup.scenario_node import ScenarioRunner
    from .stack import Stack
    spec = spec or load_spec()
    if fault in CAN_FAULTS:
        return run_can_case(fault, phase, spec, overrides)
    requests, t_f = spec.phases[phase]
    events = [*requests, *fault_events(fault, t_f, spec)]
    if fault == "selector_killed":
        # handed over (and accepted) before the kill, due after it: it must still be carried out
        last = requests[-1].value if requests else int(Gear.P)
        events.append(Event(t_f + spec.selector_request_after_s, "gear",
                            int(Gear.P if last == Gear.NOT_P else Gear.NOT_P)))
    duration = t_f + spec.horizon_s
    # the plant steps on without commands only where the controller is killed: in the other
    # rows a controller descheduled past the short idle (a loaded machine) had the plant step
    # once without its answer, and a sensor fault's reaction came a period late (6 of 5)
    idle = {"plant": {"node": {"lockstep_idle_s": spec.lockstep_idle_s}}} if fault == "controller_killed" else {}
    over = deep_merge(idle, overrides or {})
    # the figures the row is judged by, as the nodes will read them (with the row's overrides)
    plant_node = load_plant_node_params(overrides=over.get("plant"))
    period_s = plant_node.control_period_s
    cmd_timeout_s = plant_node.watchdog.command_timeout_s
    stale_wall_s = load_controller_node_params(overrides=over.get("controller")).measurement_stale_wall_s
    stack = Stack(overrides=over, real_time_factor=0.0)         # outcomes on sim time: as fast as it goes
    runner = None
    kill = {"controller_killed": "controller", "selector_killed": "selector", "plant_killed": "plant"}.get(fault)
    killed = {}
    try:
        stack.start()
        runner = ScenarioRunner(sorted(events, key=lambda e: e.t_s), duration, name="parkact_fault_matrix")
        runner.wait_ready(stack)
        stack.check_alive()

        def tick(r):
            if kill and not killed and r.t_s >= t_f:
                stack.kill(kill)
                stack.procs.pop(kill)
                killed.update(t_s=r.t_s, wall=time.monotonic())
            if fault == "plant_killed" and killed:
                st = r.status
                if st is not None and st.faults & FaultBit.MEASUREMENT_TIMEOUT:
                    killed.setdefault("detected_wall", time.monotonic())
                    return True
                return time.monotonic() - killed["wall"] > stale_wall_s + 5.0
            if fault == "controller_killed" and killed and r.trace:
                off = [s for s in r.trace if s[0] > killed["t_s"] and (not s[6] or abs(s[4]) <= 1e-9)]
                return bool(off) and r.t_s > off[0][0] + 0.2
            return False
        runner.run(wall_timeout_s=spec.wall_timeout_s, tick=tick)
        for _ in range(10):
            runner.spin_once(0.01)
        return _judge(fault, phase, runner, spec, t_f, killed, period_s, cmd_timeout_s, stale_wall_s)
    except (TimeoutError, RuntimeError) as exc:
        return Row(fault, phase, "the row runs", f"error: {str(exc).splitlines()[0]}", None, False, "stack")
    finally:
        stack.stop()
        if runner is not None:
            runner.destroy_node()


def _judge(fault, phase, runner, spec, t_f, killed, period_s, cmd_timeout_s, stale_wall_s) -> Row:
    if fault in PLANT_FAULTS:
        return evaluate(fault, phase, observation(runner, period_s), t_f, spec, source="stack")
    st = runner.status
    tr = runner.trace_array()
    if fault == "plant_killed":
        # the watchdog ticks every stale/10 (at most 0.05 s); the status then crosses DDS
        required = (f"controller: MEASUREMENT_TIMEOUT, motor off within its {stale_wall_s:.1f} s wall-clock "
                    "watchdog (+0.15 s: its tick, the status's way)")
        det = killed.get("detected_wall")
        detect = None if det is None else det - killed["wall"]
        ok = (detect is not None and detect <= stale_wall_s + 0.15 and st.state == State.FAULT
              and st.voltage == 0.0)
        observed = (f"{State(st.state).name} {fault_names(st.faults)}, command {st.voltage:.1f} V"
                    + (f", detected {detect:.2f} s after the kill (wall)" if detect is not None else ""))
        return Row(fault, phase, required, observed, detect, bool(ok), "stack")
    after = tr["t"] > killed.get("t_s", np.inf)
    cable_end = float(tr["cable"][-1])
    if fault == "controller_killed":
        required = (f"plant bridge off (open or braking) within its {cmd_timeout_s * 1e3:.0f} ms command watchdog; "
                    f"then at most {spec.stopping_distance_m * 1e3:.1f} mm further from P")
        driven = tr["bridge"].astype(bool) & (np.abs(tr["voltage"]) > 1e-9)
        off = np.flatnonzero(after & ~driven)
        stays = bool(len(off)) and not driven[off[0]:].any()
        # a sample's command_age is one period past the moment the plant decided
        detect = float(tr["command_age"][off[0]] - period_s) if len(off) else None
        away = float(tr["cable"][off[0]:].max() - tr["cable"][off[0]]) if len(off) else 0.0
        ok = (stays and detect is not None and detect <= cmd_timeout_s + period_s + 1e-9
              and away <= spec.stopping_distance_m)
        observed = (f"bridge {'off' if stays else 'ON'}"
                    + (f" {detect * 1e3:.0f} ms after the last command" if detect is not None else "")
                    + f", cable {cable_end * 1e3:.2f} mm"
                    + (f", {away * 1e3:.2f} mm further from P after the cut" if away > 1e-6 else ""))
        return Row(fault, phase, required, observed, detect, bool(ok), "stack")
    # selector_killed: the requests it had accepted are still carried out, no fault
    want = Gear(runner.events[-1].value)
    required = f"holds its gear, no fault; carries out what it had accepted ({want.name})"
    ok = st.state == State.READY and st.gear == want and not st.faults
    observed = f"{State(st.state).name} in {Gear(st.gear).name} {fault_names(st.faults)}, cable {cable_end * 1e3:.2f} mm"
    return Row(fault, phase, required, observed, None, bool(ok), "stack")


def _can_bus(spec: MatrixSpec, domain_id: int) -> tuple[str, int]:
    """(multicast group, port) of a CAN row's bus: the shipped group, a port per domain id (rows
    run side by side)."""
    from parkact_common.config import config_path
    from parkact_common.params_io import load_params
    raw = load_params([config_path("can_bridge.yaml")], "can_bridge")
    return str(raw["channel"]), spec.can_port_base + domain_id % 200


def run_can_case(fault: str, phase: str, spec: MatrixSpec, overrides: dict | None = None) -> Row:
    """A CAN row: the phase's requests are a virtual shifter's lever (the brake pressed, at
    rest) in frames through ``can_bridge``, on a bus of the row's own, paced at real time (the
    frames' cycles and staleness are wall time). At the fault time the whole bus goes silent
    (and the lever moves, unheard), or the shifter babbles spoiled frames asking another gear.
    Required: the actuator carries out what it had accepted and then holds that gear, no fault;
    the bridge counts what it refused, or reports both frames stale."""
    from diagnostic_msgs.msg import DiagnosticArray

    from parkact_bringup.scenario_node import ScenarioRunner
    from parkact_ros.qos import DIAGNOSTICS_QOS
    from parkact_selector.can_codec import open_bus
    from parkact_selector.virtual_ecu import GEARS, EcuThread, VirtualEcu
    from .stack import Stack, executable
    requests, t_f = spec.phases[phase]
    want = Gear(requests[-1].value) if requests else Gear.P
    key = {v: k for k, v in GEARS.items()}
    script = [(e.t_s, key[int(e.value)]) for e in requests]
    if fault == "can_bus_silent":
        other = key[int(Gear.NOT_P if want == Gear.P else Gear.P)]
        silence = ["silent", "mute"]
    else:
        script += [(t_f, f"babble {spec.can_babble_frames}")]
    group, port = _can_bus(spec, int(os.environ.get("ROS_DOMAIN_ID", "0") or 0))
    over = overrides or {}
    target_m = load_controller_params(overrides=over.get("controller")).gear_positions_m[want]
    stack = Stack(overrides=over, real_time_factor=1.0)
    bus = open_bus("udp_multicast", group, port)
    ecu = EcuThread(VirtualEcu(bus, "P", brake=True)).start()
    runner = None
    diag: dict[str, str] = {}

    def on_diag(m):
        for st in m.status:
            if st.name == "parkact/can_bridge":
                diag.update({kv.key: kv.value for kv in st.values})
    try:
        stack.start()
        stack.start_process("can_bridge", [str(executable("parkact_selector", "can_bridge")), "--ros-args",
                                           "-p", f"channel:={group}", "-p", f"port:={port}",
                                           "-p", f"diagnostics_period_s:={spec.can_diagnostics_period_s}"])
        runner = ScenarioRunner([], t_f + spec.horizon_s, name="parkact_fault_matrix")
        runner.create_subscription(DiagnosticArray, "/diagnostics", on_diag, DIAGNOSTICS_QOS)
        runner.wait_ready(stack)
        stack.check_alive()
        rejected_before: list[int] = []
        late_s = [0.0]                      # how long after t_fault_s the silence struck

        def tick(r):
            if fault == "can_bus_silent" and silence and r.t_s >= t_f and (
                    not requests or (r.status is not None and r.status.target_gear == want)
                    or r.t_s >= t_f + spec.can_accept_wait_s):
                # the silence strikes the shift the actuator has taken on: held until the
                # controller has it (the lever's frame, the bridge, the selector in wall time: a
                # descheduled one took longer than the 50 ms to t_fault_s beside a real-time stack)
                late_s[0] = r.t_s - t_f
                r.duration_s += late_s[0]
                for line in silence:
                    ecu.post(line)
                silence.clear()
                script.append((r.t_s + spec.can_lever_after_s, other))
            while script and r.t_s >= script[0][0]:
                line = script.pop(0)[1]
                if line.startswith("babble"):
                    rejected_before.append(int(diag.get("rejected", "0")))
                ecu.post(line)
            return False
        runner.run(wall_timeout_s=spec.wall_timeout_s, tick=tick)
        # the babble done and counted (the bridge's diagnostics come every can.diagnostics_period_s)
        settle = time.monotonic() + spec.can_count_wait_s
        while time.monotonic() < settle:
            runner.spin_once(0.02)
            if fault != "can_shifter_babbling" or (
                    ecu.ecu.babble == 0 and rejected_before
                    and int(diag.get("rejected", "0")) - rejected_before[0] >= ecu.ecu.sent["spoiled"]):
                # all counted; with frames lost on the bus this waits out can.count_wait_s
                break
        runner.spin_once(1.5 * spec.can_diagnostics_period_s)
        st = runner.status
        tr = runner.trace_array()
        cable_end = float(tr["cable"][-1]) if len(tr["t"]) else float("nan")
        held = (st.state == State.READY and st.gear == want and not st.faults
                and abs(cable_end - target_m) <= spec.at_p_m)
        if fault == "can_bus_silent":
            required = (f"the accepted shift carried out, then {want.name} held, no fault; the lever moved in the "
                        "silence unheard; the bridge reports both frames stale")
            stale = diag.get("stale: VEHICLE_STATE") == "True" and diag.get("stale: SHIFTER_REQUEST") == "True"
            ok = held and stale
            observed = (f"{State(st.state).name} in {Gear(st.gear).name} {fault_names(st.faults)}, cable "
                        f"{cable_end * 1e3:.2f} mm; stale: vehicle {diag.get('stale: VEHICLE_STATE')}, "
                        f"shifter {diag.get('stale: SHIFTER_REQUEST')}; the silence from t={t_f + late_s[0]:.3f} s")
        else:
            sent = ecu.ecu.sent["spoiled"]
            refused = int(diag.get("rejected", "0")) - (rejected_before[0] if rejected_before else 0)
            required = (f"{spec.can_babble_frames} spoiled frames asking another gear: refused, counted (at least "
                        f"{spec.can_babble_counted_min:.0%} of them: the UDP bus drops some), {want.name} carried "
                        "out and held, no fault")
            ok = held and sent == spec.can_babble_frames and refused >= spec.can_babble_counted_min * sent
            observed = (f"{State(st.state).name} in {Gear(st.gear).name} {fault_names(st.faults)}, cable "
                        f"{cable_end * 1e3:.2f} mm; {sent} spoiled frames sent, {refused} refused")
        return Row(fault, phase, required, observed, None, bool(ok), "stack")
    except (TimeoutError, RuntimeError) as exc:
        return Row(fault, phase, "the row runs", f"error: {str(exc).splitlines()[0]}", None, False, "stack")
    finally:
        ecu.stop()
        stack.stop()
        bus.shutdown()
        if runner is not None:
            runner.destroy_node()


def run_stack_matrix(cases, spec: MatrixSpec | None = None, jobs: int = 1, progress=None,
                     overrides: dict | None = None, sets=()) -> list[Row]:
    """Rows for ``cases`` [(fault, phase)]; ``jobs`` > 1 runs them in subprocesses, each on a
    domain id of its own."""
    spec = spec or load_spec()
    if jobs <= 1:
        import rclpy
        rclpy.init()
        try:
            rows = []
            for f, p in cases:
                rows.append(run_stack_case(f, p, spec, overrides))
                if progress:
                    progress(rows[-1])
            return rows
        finally:
            rclpy.try_shutdown()
    base = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    free = queue.Queue()
    for k in range(jobs):
        free.put(1 + (base + 1 + k) % 100)

    def one(case):
        f, p = case
        domain = free.get()          # a domain id is never shared by two rows running at once
        try:
            env = child_env(ROS_DOMAIN_ID=str(domain))
            sets_args = [a for kv in sets for a in ("--set", kv)]
            out = subprocess.run([sys.executable, "-m", "parkact_bringup.fault_matrix_ros", f"{f}:{p}", *sets_args],
                                 capture_output=True, text=True, env=env, timeout=spec.wall_timeout_s + 60)
        finally:
            free.put(domain)
        try:
            row = Row(**{("passed" if k == "pass" else k): v for k, v in json.loads(out.stdout).items()})
        except (ValueError, IndexError, KeyError):
            row = Row(f, p, "the row runs", f"error: {(out.stderr or out.stdout).strip()[-200:]}", None, False, "stack")
        if progress:
            progress(row)
        return row
    with ThreadPoolExecutor(jobs) as pool:
        return list(pool.map(one, cases))


def main(argv=None) -> int:
    """``python -m parkact_bringup.fault_matrix_ros FAULT:PHASE [--set NODE:NAME=VALUE ...]``: one
    row over DDS on this process's ROS_DOMAIN_ID, printed as JSON (``run_stack_matrix`` runs
    rows in parallel this way)."""
    import argparse

    from parkact_common.params_io import parse_override
    ap = argparse.ArgumentParser(prog="python -m parkact_bringup.fault_matrix_ros")
    ap.add_argument("case", metavar="FAULT:PHASE")
    ap.add_argument("--set", action="append", default=[], metavar="NODE:NAME=VALUE")
    args = ap.parse_args(argv)
    from parkact_common.parent import die_with_parent
    die_with_parent()                         # started by a command: ends with it
    fault, _, phase = args.case.partition(":")
    overrides = parse_override(args.set, ("plant", "controller", "selector"))
    import rclpy
    rclpy.init()
    try:
        row = run_stack_case(fault, phase, load_spec(), overrides)
    finally:
        rclpy.try_shutdown()
    print(json.dumps(row.as_dict()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
