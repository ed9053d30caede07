"""``parkact sim`` and ``parkact demo``: a scenario on the three node processes."""
from __future__ import annotations

import json
from pathlib import Path

from .common import (add_foxglove_options, add_timing_options, fail, foxglove_note, foxglove_port, gear_name,
                     real_time_factor, run_stem, state_name, timing_note)


def add_parsers(sub) -> None:
    def options(p):
        p.add_argument("--params", action="append", default=[], metavar="FILE",
                       help="extra ROS 2 parameter file for the nodes (e.g. config/presets/motor_filtered_test.yaml)")
        p.add_argument("--record", metavar="FILE", nargs="?", const="",
                       help="record every topic to this MCAP file (rosbag2 layout); no FILE: runs/<scenario>-<time>.mcap")
        p.add_argument("--plot", metavar="PNG", help="write a plot of the run")
        p.add_argument("--trace", metavar="NPZ", help="write the ground-truth trace (numpy .npz)")
        p.add_argument("--json", action="store_true", help="also print the summary as JSON")
        p.add_argument("--quiet", action="store_true", help="no progress lines")
        add_foxglove_options(p)
        if p.prog.endswith("sim"):
            add_timing_options(p, "paced lockstep sim time")
            p.add_argument("--rig", metavar="PORT", help="run it on the real plant: the rig node on this serial port "
                           "(or an MCU emulator's link), on the wall clock; scenarios that inject plant faults "
                           "or set plant parameters are refused")
    p = sub.add_parser("demo", help="the main job: the demo scenario on the default simulated plant")
    options(p)
    p.add_argument("--rtf", type=real_time_factor, metavar="X",
                   help="paced at X simulated seconds per wall second (default 1.0, as shipped); 0: as fast as it can")
    p.set_defaults(func=cmd_demo)
    p = sub.add_parser("sim", help="run a scenario (config/scenarios/NAME.yaml or a file)")
    p.add_argument("--scenario", required=True, metavar="NAME_OR_FILE")
    options(p)
    p.set_defaults(func=cmd_sim, default_plot=False, default_record=False)


def print_phases(phases):
    print(f"{'phase':24s} {'start s':>8s} {'dur s':>7s} {'peak A':>7s} {'cable mm':>9s}  state / faults")
    for p in phases:
        print(f"{p['phase'][:24]:24s} {p['start_s']:8.3f} {p['duration_s']:7.3f} {p['peak_current_a']:7.2f} "
              f"{p['final_cable_m'] * 1e3:9.3f}  {p['state']} / {p['faults']}")


def progress_line(r) -> None:
    st = r.status
    state = "no status yet" if st is None else f"{state_name(st.state):15s} gear {gear_name(st.gear):7s}"
    cable = r.trace[-1][1] * 1e3 if r.trace else float("nan")
    print(f"  t={r.t_s:6.3f} s  {state}  cable {cable:6.2f} mm", flush=True)


def cmd_sim(args) -> int:
    from parkact_bringup.run_ros import RunError, run_scenario
    from parkact_sim.scenario import ScenarioError, load_scenario
    rig = getattr(args, "rig", None)          # (demo has no --rig: the simulated plant only)
    try:
        sc = load_scenario(args.scenario)
    except ScenarioError as exc:
        return fail(str(exc))
    timing = "realtime" if args.realtime or rig else "lockstep"
    if rig and any(ev.kind == "fault" for ev in sc.events):
        return fail(f"scenario {sc.name} injects plant faults: a rig takes none (run it on the simulated plant)")
    if rig and any(ev.kind == "supply" for ev in sc.events):
        return fail(f"scenario {sc.name} sets the supply: a rig's is its bench supply (run it on the simulated plant)")
    stem = run_stem(sc.name)
    record = args.record
    if record == "" or (record is None and args.default_record):
        record = stem + ".mcap"
    if record and Path(record).exists():
        return fail(f"{record} exists: refusing to overwrite a recording")
    note = f"the rig on {rig}, wall clock" if rig else timing_note(timing, args.rtf)
    print(f"parkact: scenario {sc.name} ({sc.description}); {note}, {sc.duration_s:.2f} s{foxglove_note(args)}")
    try:
        res = run_scenario(sc, timing, {n: [Path(p) for p in args.params] for n in ("plant", "controller", "selector")},
                           record, None if args.quiet else progress_line, real_time_factor=args.rtf,
                           rig_port=rig, foxglove_port=foxglove_port(args))
    except RunError as exc:
        return fail(str(exc), 1)
    if res.interrupted:
        print("parkact: interrupted; the nodes are stopped")
        return 130
    print_phases(res.phases)
    if not res.nodes_ok:
        fail(f"node exit codes {res.node_exit_codes}", 1)
    for f in res.unprovoked_faults:
        fail(f"the controller latched {f['faults']} at t={f['t_s']:.3f} s, before the scenario injected any "
             f"fault: {f['message']}", 1)
    print(f"parkact: {res.sim_s:.3f} s simulated in {res.wall_s:.2f} s wall")
    if args.trace:
        import numpy as np
        np.savez(args.trace, **res.trace)
        print(f"parkact: trace written to {args.trace}")
    if record:
        print(f"parkact: recorded to {record} (parkact report {record})")
    if args.json:
        print(json.dumps(res.summary()))
    plot = args.plot or (stem + ".png" if args.default_plot else None)
    if plot and len(res.trace["t"]):
        from parkact_sim.plot import write_plot
        write_plot(res.trace, res.log, plot, f"parkact {sc.name}")
        print(f"parkact: plot written to {plot}")
    return 0 if res.clean else 1


def cmd_demo(args) -> int:
    args.scenario = "demo"
    args.realtime = False
    args.default_plot = True
    args.default_record = True
    return cmd_sim(args)
