"""``parkact``: everything a user does with the stack here (run, shift, fault, record, ...).

Each command's ``--help`` says what it does. Commands that a later issue delivers say so
and exit with code 3; they never pretend.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import signal
import sys
import time
from pathlib import Path

NOT_YET = 3


def runs_dir() -> Path:
    root = Path(os.environ.get("PARKACT_ROOT", "."))
    d = root / "runs"
    d.mkdir(exist_ok=True)
    return d


def not_yet(what: str, issue: str) -> int:
    print(f"parkact: {what} is not implemented yet (it comes with {issue}); nothing was done", file=sys.stderr)
    return NOT_YET


# ---------------------------------------------------------------------------- sim / demo
def cmd_sim(args) -> int:
    from .scenario import ScenarioError, load_scenario
    try:
        sc = load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"parkact: {exc}", file=sys.stderr)
        return 2
    import rclpy

    from .scenario_node import ScenarioRunner
    from .stack import Stack
    timing = "realtime" if args.realtime else "lockstep"
    extra = {n: [Path(p) for p in args.params] for n in ("plant", "controller", "selector")}
    print(f"parkact: scenario {sc.name} ({sc.description}); {timing}, {sc.duration_s:.2f} s")
    record = args.record
    if record == "" or (record is None and args.default_record):
        record = str(runs_dir() / f"{sc.name}-{datetime.datetime.now():%Y%m%d-%H%M%S}.mcap")
    if record and Path(record).exists():
        print(f"parkact: {record} exists: refusing to overwrite a recording", file=sys.stderr)
        return 2
    stack = Stack(timing=timing, overrides={"plant": sc.plant, "controller": sc.controller}, extra_params=extra,
                  record=record)
    rclpy.init()
    runner = None
    interrupted = False

    def on_sigint(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_sigint)
    wall0 = time.monotonic()
    failed = None
    try:
        stack.start()
        runner = ScenarioRunner(sc.events, sc.duration_s)
        runner.wait_ready(recorder=bool(record))
        stack.check_alive()

        def progress(r):
            st = r.status
            state = f"{st.state}" if st is None else f"{_state(st.state):15s} gear {_gear(st.gear):7s}"
            cable = r.trace[-1][1] * 1e3 if r.trace else float("nan")
            print(f"  t={r.t_s:6.3f} s  {state}  cable {cable:6.2f} mm", flush=True)
        runner.run(progress=None if args.quiet else progress)
    except KeyboardInterrupt:
        interrupted = True
        print("parkact: interrupted; stopping the nodes", file=sys.stderr)
    except (TimeoutError, RuntimeError, FileNotFoundError) as exc:
        failed = exc
    finally:
        # whatever happened, no node process outlives the command
        wall = time.monotonic() - wall0
        codes = stack.stop()
    if failed is not None:
        print(f"parkact: {failed}", file=sys.stderr)
        for name, text in stack.logs().items():
            if text.strip():
                print(f"--- {name} log (tail) ---\n{text[-1500:]}", file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    if runner is None:
        rclpy.try_shutdown()
        return 130
    phases = runner.phases()
    trace = runner.trace_array()
    rclpy.try_shutdown()
    print_phases(phases)
    bad = {n: c for n, c in codes.items() if c not in (0, -signal.SIGINT)}
    if bad:
        print(f"parkact: node exit codes {bad}", file=sys.stderr)
        logs = stack.logs()
        for name in bad:
            print(f"--- {name} log (tail) ---\n{logs[name][-2000:]}", file=sys.stderr)
    print(f"parkact: {runner.t_s:.3f} s simulated in {wall:.2f} s wall")
    if args.trace:
        import numpy as np
        np.savez(args.trace, **trace)
        print(f"parkact: trace written to {args.trace}")
    if record:
        print(f"parkact: recorded to {record} (parkact report {record})")
    if args.json:
        print(json.dumps({"phases": phases, "sim_s": runner.t_s, "wall_s": wall, "record": record}))
    plot = args.plot
    if plot is None and args.default_plot:
        plot = str(runs_dir() / f"{sc.name}-{datetime.datetime.now():%Y%m%d-%H%M%S}.png")
    if plot and len(trace["t"]):
        write_plot(trace, runner.log, plot, f"parkact {sc.name}")
        print(f"parkact: plot written to {plot}")
    return 130 if interrupted else (1 if bad else 0)


def _state(code) -> str:
    from parkact_common.codes import State
    try:
        return State(code).name
    except ValueError:
        return str(code)


def _gear(code) -> str:
    from parkact_common.codes import Gear
    try:
        return Gear(code).name
    except ValueError:
        return str(code)


def print_phases(phases):
    print(f"{'phase':24s} {'start s':>8s} {'dur s':>7s} {'peak A':>7s} {'cable mm':>9s}  state / faults")
    for p in phases:
        print(f"{p['phase'][:24]:24s} {p['start_s']:8.3f} {p['duration_s']:7.3f} {p['peak_current_a']:7.2f} "
              f"{p['final_cable_m'] * 1e3:9.3f}  {p['state']} / {p['faults']}")


def write_plot(trace, log, path, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = trace["t"]
    fig, ax = plt.subplots(3, 1, sharex=True, figsize=(9, 7))
    ax[0].plot(t, trace["cable"] * 1e3, label="cable")
    ax[0].plot(t, trace["runner"] * 1e3, label="drive runner", alpha=0.8)
    ax[0].set_ylabel("position [mm]")
    ax[0].legend(loc="upper right")
    ax[1].plot(t, trace["voltage"], color="tab:green")
    ax[1].set_ylabel("applied voltage [V]")
    ax[2].plot(t, trace["current"], color="tab:red")
    ax[2].set_ylabel("current [A]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
        for te, _ in log:
            a.axvline(te, color="k", lw=0.5, alpha=0.4)
    ax[0].set_title(title)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def cmd_demo(args) -> int:
    args.scenario = "demo"
    args.realtime = False
    args.default_plot = True
    args.default_record = True
    return cmd_sim(args)


# ---------------------------------------------------------------------------- up / shift / fault
def cmd_up(args) -> int:
    from .stack import Stack
    timing = "lockstep" if args.lockstep else "realtime"
    stack = Stack(timing=timing, wait_for_start=False,
                  extra_params={n: [Path(p) for p in args.params] for n in ("plant", "controller", "selector")})
    stack.start()
    print(f"parkact: plant, controller and selector running ({timing}); Ctrl-C stops them; logs in {stack.log_dir}")
    try:
        while True:
            time.sleep(0.5)
            stack.check_alive()
    except KeyboardInterrupt:
        pass
    except RuntimeError as exc:
        print(f"parkact: {exc}", file=sys.stderr)
        stack.stop()
        return 1
    codes = stack.stop()
    print(f"parkact: stopped ({codes})")
    return 0


def cmd_shift(args) -> int:
    import rclpy
    from parkact_msgs.action import Shift
    from rclpy.action import ActionClient

    from parkact_common.codes import parse_gear
    try:
        gear = parse_gear(args.gear)
    except ValueError as exc:
        print(f"parkact: {exc}", file=sys.stderr)
        return 2
    rclpy.init()
    node = rclpy.create_node("parkact_shift")
    client = ActionClient(node, Shift, "/parkact/shift")
    try:
        if not client.wait_for_server(timeout_sec=args.timeout):
            print("parkact: no /parkact/shift action server (is the stack up? parkact up)", file=sys.stderr)
            return 1
        goal = Shift.Goal()
        goal.gear = int(gear)
        fut = client.send_goal_async(goal)
        rclpy.spin_until_future_complete(node, fut, timeout_sec=args.timeout)
        handle = fut.result()
        if handle is None:
            print(f"parkact: no answer to the shift goal within {args.timeout:g} s", file=sys.stderr)
            return 1
        if not handle.accepted:
            print("parkact: shift goal rejected", file=sys.stderr)
            return 1
        res_fut = handle.get_result_async()
        rclpy.spin_until_future_complete(node, res_fut, timeout_sec=args.timeout)
        if res_fut.result() is None:
            print("parkact: no result within the timeout", file=sys.stderr)
            return 1
        r = res_fut.result().result
        print(f"{'ok' if r.success else 'FAILED'}: {r.message}; gear {_gear(r.gear)}, "
              f"position {r.position * 1e3:.3f} mm, {r.duration:.3f} s")
        return 0 if r.success else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def cmd_fault(args) -> int:
    import rclpy
    from parkact_msgs.srv import InjectFault

    from parkact_common.ros import call_service

    from .scenario import FAULT_NAMES
    if args.kind not in FAULT_NAMES:
        print(f"parkact: unknown fault {args.kind!r}; known: {', '.join(FAULT_NAMES)}", file=sys.stderr)
        return 2
    rclpy.init()
    node = rclpy.create_node("parkact_fault")
    cli = node.create_client(InjectFault, "/parkact/plant/inject_fault")
    try:
        if not cli.wait_for_service(timeout_sec=args.timeout):
            print("parkact: no /parkact/plant/inject_fault service (is a simulated plant up?)", file=sys.stderr)
            return 1
        req = InjectFault.Request()
        req.fault = int(FAULT_NAMES[args.kind])
        resp = call_service(cli, req, lambda t: rclpy.spin_once(node, timeout_sec=t), args.timeout)
        if resp is None:
            print("parkact: no answer from the plant", file=sys.stderr)
            return 1
        print(resp.message)
        return 0 if resp.success else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


# ---------------------------------------------------------------------------- record / replay / report
def cmd_record(args) -> int:
    """The recorder node in the foreground; Ctrl-C finalises the file."""
    from .stack import executable
    if Path(args.file).exists():
        print(f"parkact: {args.file} exists: refusing to overwrite a recording", file=sys.stderr)
        return 2
    cmd = [str(executable("parkact_tools", "recorder")), "--ros-args", "-p", f"output:={args.file}",
           "-p", f"compression:={args.compression}"]
    if args.topics:
        cmd += ["-p", "topics:=[" + ",".join(args.topics) + "]"]
    os.execv(cmd[0], cmd)


def _load_bag(path, topics=None):
    from .bag import BagError, read_bag
    try:
        bag = read_bag(path, topics)
    except BagError as exc:
        print(f"parkact: {exc}", file=sys.stderr)
        return None
    if bag.recovered:
        print(f"parkact: {bag.note}", file=sys.stderr)
    return bag


def cmd_replay(args) -> int:
    bag = _load_bag(args.file, args.topics)
    if bag is None:
        return 2
    if args.topics:
        missing = [t for t in args.topics if t not in bag.topics]
        if missing:
            print(f"parkact: {args.file} has no {', '.join(missing)} (topics: {', '.join(sorted(bag.topics))})",
                  file=sys.stderr)
            return 2
    if not args.rate > 0:
        print("parkact: --rate must be > 0", file=sys.stderr)
        return 2
    import rclpy

    from .replay_node import Replayer
    rclpy.init()
    node = Replayer(bag, args.rate, args.topics, args.clock)
    try:
        node.wait_for_subscribers(list(node.pubs), timeout_s=args.wait)
        loops = 0
        while True:
            n = node.play_once()
            loops += 1
            print(f"parkact: replayed {n} messages ({loops})", flush=True)
            if not args.loop:
                break
        if not node.flush(timeout_s=args.ack_wait):
            print(f"parkact: replay: not every subscriber acknowledged the last messages in {args.ack_wait} s",
                  file=sys.stderr)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def cmd_report(args) -> int:
    from .bag import BagError
    from .report import compare, plot, report
    bag = _load_bag(args.file)
    if bag is None:
        return 2
    try:
        sig, phs, rows = report(bag)
        other = None
        if args.compare:
            ob = _load_bag(args.compare)
            if ob is None:
                return 2
            osig, ophs, _ = report(ob)
            other = (osig, ophs)
    except BagError as exc:
        print(f"parkact: {exc}", file=sys.stderr)
        return 2
    print(f"{args.file}: {len(bag.messages)} messages on {len(bag.topics)} topics; signals from {sig.source}")
    for topic, n in sorted(bag.undecodable.items()):
        print(f"parkact: {n} messages on {topic} do not decode with the recorded schema: skipped", file=sys.stderr)
    print(f"{'phase':18s} {'start s':>8s} {'dur s':>7s} {'rise ms':>8s} {'settle ms':>9s} {'over %':>7s} "
          f"{'peak A':>7s} {'rms A':>6s} {'final mm':>9s} {'return ms':>9s}")

    def f(row, key, scale=1.0, fmt="{:.1f}"):
        v = row.get(key)
        return fmt.format(v * scale) if v is not None else "-"
    for r in rows:
        print(f"{r['phase'][:18]:18s} {r['start_s']:8.3f} {r['duration_s']:7.3f} {f(r, 'rise_s', 1e3):>8s} "
              f"{f(r, 'settle_s', 1e3):>9s} {f(r, 'overshoot_frac', 100, '{:.2f}'):>7s} {f(r, 'peak_current_a'):>7s} "
              f"{f(r, 'rms_current_a', 1, '{:.2f}'):>6s} {f(r, 'final_position_m', 1e3, '{:.3f}'):>9s} "
              f"{f(r, 'return_s', 1e3):>9s}")
    result = {"phases": rows, "recovered": bag.recovered}
    if other is not None:
        cmp = compare((sig, phs), other)
        print(f"NRMSE against {args.compare} (aligned on the phase starts):")
        for r in cmp:
            print("  " + f"{r['phase'][:18]:18s} " + "  ".join(f"{k} {v * 100:.2f} %" for k, v in r.items() if k != "phase"))
        result["compare"] = cmp
    if args.plot:
        plot(sig, phs, args.plot, f"parkact report: {Path(args.file).name}",
             other[0] if other else None, other[1] if other else None,
             (Path(args.file).stem, Path(args.compare).stem if args.compare else ""))
        print(f"parkact: plot written to {args.plot}")
    if args.json:
        print(json.dumps(result))
    return 0


def cmd_faults(args) -> int:
    from parkact_common.params_io import ParameterError

    from .fault_matrix import FAULTS, PLANT_FAULTS, load_spec, run_core_case
    try:
        spec = load_spec(args.spec)
    except (OSError, ParameterError, KeyError, TypeError, ValueError) as exc:
        print(f"parkact: faults: bad matrix file: {exc}", file=sys.stderr)
        return 2
    overrides: dict = {}
    for kv in args.set or []:
        try:
            key, value = kv.split("=", 1)
            node, dotted = key.split(":", 1)
            if node not in ("plant", "controller", "selector"):
                raise ValueError
        except ValueError:
            print(f"parkact: faults: --set {kv!r}: expected NODE:dotted.name=VALUE (NODE plant, controller, "
                  "selector)", file=sys.stderr)
            return 2
        import yaml

        from parkact_common.params_io import deep_merge, unflatten
        overrides = deep_merge(overrides, {node: unflatten({dotted: yaml.safe_load(value)})})
    faults = args.fault or list(PLANT_FAULTS if args.core else FAULTS)
    phases = args.phase or list(spec.phases)
    cases = [(f, p) for f in faults for p in phases]
    if args.only:
        cases = [tuple(c.split(":", 1)) for c in args.only]
    bad = [c for c in cases if len(c) != 2 or c[0] not in FAULTS or c[1] not in spec.phases
           or (args.core and c[0] not in PLANT_FAULTS)]
    if bad:
        print(f"parkact: faults: unknown case(s) {bad}; faults {', '.join(PLANT_FAULTS if args.core else FAULTS)}; "
              f"phases {', '.join(spec.phases)}", file=sys.stderr)
        return 2

    def show(r):
        det = "-" if r.detect_s is None else f"{r.detect_s * 1e3:.0f} ms"
        print(f"{'PASS' if r.passed else 'FAIL'} {r.fault:22s} {r.phase:17s} {det:>8s}  {r.observed}", flush=True)
        if not r.passed:
            print(f"     required: {r.required}", flush=True)
    quiet = args.json
    if args.core:
        if not quiet:
            print("fault x phase on the closed-loop core (plant + controller, no DDS)")
        rows = [run_core_case(f, p, spec) for f, p in cases]
        if not quiet:
            for r in rows:
                show(r)
    else:
        from .fault_matrix_ros import run_stack_matrix
        if not quiet:
            print(f"fault x phase on the stack: three node processes in lockstep over DDS, "
                  f"{len(cases)} rows, {args.jobs} at a time")
        t0 = time.monotonic()
        rows = run_stack_matrix(cases, spec, jobs=args.jobs, progress=None if quiet else show,
                                overrides=overrides, sets=args.set or [])
        if not quiet:
            print(f"({time.monotonic() - t0:.0f} s)")
    if args.json:
        print(json.dumps([r.as_dict() for r in rows]))
    else:
        print(f"{sum(r.passed for r in rows)} of {len(rows)} as required")
    return 0 if all(r.passed for r in rows) else 1


# ---------------------------------------------------------------------------- bench
def cmd_bench(args) -> int:
    if args.what == "plant":
        from .bench import bench_plant
        return bench_plant(args.json)
    if args.what == "control":
        from .control_metrics import control_report
        rows = control_report()
        if args.json:
            print(json.dumps(rows["chosen"] | {"filtered_test": rows["filtered_test"]}))
        else:
            print("P -> not-P, customer gearbox, 12 mm (closed-loop simulation of the plant and controller cores)")
            for name, r in rows.items():
                print(f"  {name:14s} settle {r['settle_s'] * 1e3:6.1f} ms  bang-bang {r['bangbang_s'] * 1e3:6.1f} ms  "
                      f"ratio {r['settle_ratio']:.2f}  overshoot {r['overshoot_frac'] * 100:.2f} %  "
                      f"final error {r['final_error_m'] * 1e6:+.1f} um  spring loading {r['spring_load_s'] * 1e3:.0f} ms, "
                      f"peak {r['spring_load_peak_a']:.1f} A")
        return 0
    if args.what in ("stack", "floor"):
        from .loop_floor import MAX_DURATION_S
        if not 0.0 < args.duration <= MAX_DURATION_S:
            print(f"parkact bench: --duration {args.duration} outside (0, {MAX_DURATION_S:g}] s", file=sys.stderr)
            return 2
    if args.what == "stack":
        from .bench_ros import bench_stack
        return bench_stack(args.json, args.duration)
    if args.what == "floor":
        from .loop_floor import bench_floor
        return bench_floor(args.json, args.duration)
    from .bench_ros import bench_record
    return bench_record(args.json)


def cmd_tune(args) -> int:
    import yaml

    from .control_metrics import tune
    gains = tune(max_iter=args.iterations, samples=args.samples, seed=args.seed)
    out = {"controller": {"ros__parameters": {"gains": gains}}}
    Path(args.out).write_text("# written by `parkact tune`: PID gains and reference limits per condition\n"
                              + yaml.safe_dump(out, sort_keys=False))
    print(f"parkact: gains written to {args.out} (use it with --params, or copy it into config/controller.yaml)")
    return 0


# ---------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="parkact", description="Shift-by-wire park actuator: simulate, run, test.")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def sim_options(p):
        p.add_argument("--params", action="append", default=[], metavar="FILE",
                       help="extra ROS 2 parameter file for the nodes (e.g. config/presets/motor_filtered_test.yaml)")
        p.add_argument("--record", metavar="FILE", nargs="?", const="",
                       help="record every topic to this MCAP file (rosbag2 layout); no FILE: runs/<scenario>-<time>.mcap")
        p.add_argument("--plot", metavar="PNG", help="write a plot of the run")
        p.add_argument("--trace", metavar="NPZ", help="write the ground-truth trace (numpy .npz)")
        p.add_argument("--json", action="store_true", help="also print the summary as JSON")
        p.add_argument("--quiet", action="store_true", help="no progress lines")

    p = sub.add_parser("demo", help="the main job: the demo scenario on the default simulated plant")
    sim_options(p)
    p.set_defaults(func=cmd_demo)
    p = sub.add_parser("sim", help="run a scenario (config/scenarios/NAME.yaml or a file)")
    p.add_argument("--scenario", required=True, metavar="NAME_OR_FILE")
    p.add_argument("--realtime", action="store_true", help="wall-clock timing instead of lockstep sim time")
    sim_options(p)
    p.set_defaults(func=cmd_sim, default_plot=False, default_record=False)
    p = sub.add_parser("up", help="start the three nodes and keep them running (real time)")
    p.add_argument("--lockstep", action="store_true", help="lockstep sim time (runs as fast as it can)")
    p.add_argument("--params", action="append", default=[], metavar="FILE")
    p.set_defaults(func=cmd_up)
    p = sub.add_parser("shift", help="ask a running stack to shift; print the result")
    p.add_argument("gear", help="P or notP")
    p.add_argument("--timeout", type=float, default=15.0)
    p.set_defaults(func=cmd_shift)
    p = sub.add_parser("fault", help="inject a fault into a running simulated plant")
    p.add_argument("kind", help="power_loss, power_restore, position_sensor_open, position_sensor_stuck, "
                                "current_sensor_open, cable_blocked, clear")
    p.add_argument("--timeout", type=float, default=5.0)
    p.set_defaults(func=cmd_fault)
    p = sub.add_parser("record", help="record topics to a rosbag2-compatible MCAP file until Ctrl-C")
    p.add_argument("file")
    p.add_argument("--topics", nargs="*", help="only these topics (default: all)")
    p.add_argument("--compression", choices=("zstd", "none"), default="zstd")
    p.set_defaults(func=cmd_record)
    p = sub.add_parser("replay", help="republish a recording with its original timing")
    p.add_argument("file")
    p.add_argument("--rate", type=float, default=1.0, help="time scale (2: twice as fast)")
    p.add_argument("--loop", action="store_true")
    p.add_argument("--topics", nargs="*", help="only these topics")
    p.add_argument("--clock", action="store_true", help="publish /clock from the recording")
    p.add_argument("--wait", type=float, default=2.0, help="seconds to wait for subscribers first")
    p.add_argument("--ack-wait", type=float, default=5.0,
                   help="seconds to wait at the end for reliable subscribers to acknowledge everything")
    p.set_defaults(func=cmd_replay)
    p = sub.add_parser("report", help="per-phase metrics and a plot of a recorded run; --compare another")
    p.add_argument("file")
    p.add_argument("--plot", metavar="PNG")
    p.add_argument("--compare", metavar="OTHER")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_report)
    p = sub.add_parser("faults", help="fault x phase matrix: detection, reaction, outcome (the stack in lockstep)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--core", action="store_true", help="plant faults on the closed-loop core only (no DDS, seconds)")
    p.add_argument("--fault", action="append", help="only this fault (repeatable)")
    p.add_argument("--phase", action="append", help="only this phase (repeatable)")
    p.add_argument("--only", action="append", metavar="FAULT:PHASE", help="only this row (repeatable)")
    p.add_argument("--jobs", type=int, default=1, help="rows at a time, each on its own ROS_DOMAIN_ID")
    p.add_argument("--spec", help="matrix file (default config/faults.yaml)")
    p.add_argument("--set", action="append", metavar="NODE:NAME=VALUE",
                   help="a parameter override for the stack rows, e.g. plant:node.watchdog_reaction=brake")
    p.set_defaults(func=cmd_faults)
    p = sub.add_parser("soak", help="N P<->not-P cycles in lockstep: faults, shift-time spread, memory growth")
    p.add_argument("--cycles", type=int, default=100)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_soak)
    p = sub.add_parser("twohost", help="the stack across two network namespaces (plant | controller+selector): "
                                       "the demo, then the link cut mid-shift and restored")
    p.add_argument("--json", action="store_true")
    p.add_argument("--skip-demo", action="store_true")
    p.add_argument("--realtime", action="store_true", help="the link cut in real time (default: lockstep, whose "
                                                          "outcome does not depend on the machine's load)")
    p.add_argument("--logs", metavar="DIR", help="keep the node logs and the plant host's recording here")
    p.add_argument("--inner", nargs=2, type=int, metavar=("PLANT_PID", "CTL_PID"), help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_twohost)
    p = sub.add_parser("bench", help="performance figures: plant, control, stack, floor, record")
    p.add_argument("what", choices=("plant", "control", "stack", "floor", "record"),
                   help="floor: the real-time plant's loop without ROS (what the machine itself misses)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--duration", type=float, default=60.0, help="stack, floor: seconds of the real-time run")
    p.set_defaults(func=cmd_bench)
    p = sub.add_parser("tune", help="optimise PID gains and reference limits per shift condition on both motor sets")
    p.add_argument("--out", default="runs/tuned_gains.yaml", help="ROS 2 params file to write")
    p.add_argument("--samples", type=int, default=200, help="global random-search samples per condition")
    p.add_argument("--iterations", type=int, default=120, help="Nelder-Mead iterations per condition")
    p.add_argument("--seed", type=int, default=1)
    p.set_defaults(func=cmd_tune)
    return ap


def cmd_soak(args) -> int:
    if args.cycles < 1:
        print("parkact: soak: --cycles must be >= 1", file=sys.stderr)
        return 2
    import rclpy

    from .soak_ros import run_soak
    rclpy.init()

    def progress(r):
        st = r.status
        print(f"  t={r.t_s:7.1f} s  {_state(st.state) if st else '?':10s} {_gear(st.gear) if st else '':6s}", flush=True)
    try:
        res = run_soak(args.cycles, None if args.json else progress)
    except (TimeoutError, RuntimeError) as exc:
        print(f"parkact: soak: {exc}", file=sys.stderr)
        return 1
    finally:
        rclpy.try_shutdown()
    if args.json:
        print(json.dumps(res))
    else:
        print(f"{res['cycles']} cycles, {res['sim_s']:.1f} s simulated in {res['wall_s']:.1f} s wall; "
              f"ends {res['final_state']} in {res['final_gear']}; faults: {', '.join(res['faults']) or 'none'}")
        for k, s in res["shifts"].items():
            if s["n"]:
                print(f"  {k:11s} {s['n']:5d} shifts  mean {s['mean_s'] * 1e3:7.2f} ms  min {s['min_s'] * 1e3:7.2f}  "
                      f"p99 {s['p99_s'] * 1e3:7.2f}  max {s['max_s'] * 1e3:7.2f}  spread (max-min)/mean "
                      f"{s['spread_frac'] * 100:.2f} %, std/mean {s['cv_frac'] * 100:.2f} %  (slowest requested at {', '.join(f'{t:.1f}' for t in s['slowest_at_s'])} s)")
        for n, m in res["memory"].items():
            g = m["growth_mb"]
            print(f"  {n:11s} RSS {m['start_mb'] or 0:7.1f} -> {m['end_mb'] or 0:7.1f} MB"
                  + (f"  ({g:+.2f} MB)" if g is not None else ""))
    n_shifts = sum(s["n"] for s in res["shifts"].values())
    ok = not res["faults"] and n_shifts == res["shifts_expected"]
    return 0 if ok else 1


def cmd_twohost(args) -> int:
    """The plant on one network namespace, controller + selector on another (netns.py)."""
    from .netns import NamespaceError, TwoHosts
    if args.inner:
        return _twohost_inner(args)
    ok, why = TwoHosts.available()
    if not ok:
        print(f"parkact: twohost: not possible on this machine: {why}", file=sys.stderr)
        return 4
    import subprocess
    try:
        with TwoHosts() as net:
            env = dict(os.environ, **net.env(net.ctl))
            cmd = [*net.ctl.prefix(), sys.executable, "-m", "parkact_tools.cli", "twohost", "--inner",
                   str(net.plant.pid), str(net.ctl.pid)]
            cmd += ["--json"] if args.json else []
            cmd += ["--skip-demo"] if args.skip_demo else []
            cmd += ["--realtime"] if args.realtime else []
            cmd += ["--logs", args.logs] if args.logs else []
            print(f"parkact: hosts up: plant {net.plant.address} ({net.plant.device}) <-> "
                  f"controller+selector {net.ctl.address} ({net.ctl.device})", file=sys.stderr, flush=True)
            return subprocess.run(cmd, env=env).returncode
    except NamespaceError as exc:
        print(f"parkact: twohost: {exc}", file=sys.stderr)
        return 4


def _twohost_inner(args) -> int:
    import tempfile

    import rclpy

    from .netns import TwoHosts
    from .twohost_ros import run_demo, run_partition
    net = TwoHosts.attach(*args.inner)
    logs = Path(args.logs) if args.logs else Path(tempfile.mkdtemp(prefix="parkact-twohost-"))
    rclpy.init()
    result = {"logs": str(logs)}
    try:
        if not args.skip_demo:
            result["demo"] = run_demo(net, logs)
            if not args.json:
                d = result["demo"]
                print(f"demo across the link: {'ok' if d['ok'] else 'FAILED'}: not-P at {d['reached_not_p_at_s']} s, "
                      f"ends {d['final_state']} with the cable at {d['final_cable_m'] * 1e3:.2f} mm "
                      f"({d['wall_s']:.1f} s wall)", flush=True)
        result["partition"] = run_partition(net, logs, "realtime" if args.realtime else "lockstep")
    except (TimeoutError, RuntimeError) as exc:
        result["error"] = str(exc)
    finally:
        rclpy.try_shutdown()
    p = result.get("partition", {})
    if args.json:
        print(json.dumps(result))
    else:
        if "error" in result:
            print(f"parkact: twohost: {result['error']} (logs in {logs})", file=sys.stderr)
        if p:
            def ms(key):
                v = p.get(key)
                return "-" if v is None else f"{v * 1e3:.0f} ms"
            print(f"link cut mid-shift at {p.get('cable_at_cut_m', float('nan')) * 1e3:.2f} mm:\n"
                  f"  controller: {p.get('controller_state')} MEASUREMENT_TIMEOUT after {ms('controller_detect_s')} "
                  f"(wall), command {p.get('controller_voltage_v', float('nan')):.1f} V\n"
                  f"  plant: motor stopped {ms('plant_stopped_after_last_command_s')} after the last command "
                  f"(watchdog {ms('plant_watchdog_s')}), bridge open after {ms('plant_bridge_open_after_s')}; "
                  f"cable {p.get('cable_travel_after_stop_m', float('nan')) * 1e3:.2f} mm further\n"
                  f"  link up: plant seen again in {p.get('rediscovery_s', float('nan')):.2f} s; reset; not-P reached "
                  f"again: {'yes' if p.get('recovered') else 'NO'}\n"
                  f"{'ok' if p.get('ok') else 'FAILED'}")
    ok = "error" not in result and p.get("ok") and result.get("demo", {"ok": True})["ok"]
    return 0 if ok else 1


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
