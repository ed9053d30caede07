"""``parkact record``, ``replay``, ``report``: recordings (rosbag2-compatible MCAP)."""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from .common import add_foxglove_options, foxglove_note, foxglove_port



def add_parsers(sub) -> None:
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
    add_foxglove_options(p)
    p.set_defaults(func=cmd_replay)
    p = sub.add_parser("report", help="per-phase metrics and a plot of a recorded run; --compare another")
    p.add_argument("file")
    p.add_argument("--plot", metavar="PNG")
    p.add_argument("--compare", metavar="OTHER")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_report)


def cmd_record(args) -> int:
    """The recorder node in the foreground; Ctrl-C finalises the file."""
    from parkact_bringup.stack import executable
    if Path(args.file).exists():
        print(f"parkact: {args.file} exists: refusing to overwrite a recording", file=sys.stderr)
        return 2
    cmd = [str(executable("parkact_bag", "recorder")), "--ros-args", "-p", f"output:={args.file}",
           "-p", f"compression:={args.compression}"]
    if args.topics:
        cmd += ["-p", "topics:=[" + ",".join(args.topics) + "]"]
    os.execv(cmd[0], cmd)


def _load_bag(path, topics=None):
    from parkact_bag.reader import read_bag
    from parkact_bag.schema import BagError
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
    from parkact_bag.player_node import play
    from parkact_bringup.stack import serve_foxglove
    with serve_foxglove(foxglove_port(args)):
        if foxglove_port(args):
            print(f"parkact: replaying{foxglove_note(args)}", flush=True)
        acked = play(bag, args.rate, args.topics, args.clock, args.loop, args.wait, args.ack_wait,
                     lambda n, loops: print(f"parkact: replayed {n} messages ({loops})", flush=True))
    if not acked:
        print(f"parkact: replay: not every subscriber acknowledged the last messages in {args.ack_wait} s",
              file=sys.stderr)
    return 0


def cmd_report(args) -> int:
    from parkact_bag.schema import BagError
    from parkact_bag.report import compare, plot, report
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
    from parkact_bag.losses import METADATA_NAME, from_metadata
    if METADATA_NAME in bag.metadata:
        losses = from_metadata(bag.metadata[METADATA_NAME])
        result["losses"] = losses
        print("samples missing, as the recorder counted them (from the stamps; lost in the middleware):")
        for topic, c in losses.items():
            print(f"  {topic:28s} {c['missing_by_stamp']:6d} of {c['samples'] + c['missing_by_stamp']:7d}; "
                  f"{c['middleware_lost']} lost in DDS"
                  + (f"; silent for the last {c['silent_at_end_s']:.1f} s with its writer there (lost in DDS, "
                     "or the writer paused)" if c.get("silent_at_end_s") else ""))
    elif not bag.recovered:
        print("(no loss counts in this file: recorded by another tool, or nothing at 1 kHz was recorded)")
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
