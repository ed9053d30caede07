"""``parkact twohost``: the stack across two network namespaces."""
from __future__ import annotations

import json
import os
import subprocess
import sys

from .common import fail


def add_parsers(sub) -> None:
    p = sub.add_parser("twohost", help="the stack across two network namespaces (plant | controller+selector): "
                                       "the demo, then the link cut mid-shift and restored")
    p.add_argument("--json", action="store_true")
    p.add_argument("--skip-demo", action="store_true")
    p.add_argument("--realtime", action="store_true", help="the link cut in real time (default: lockstep, whose "
                                                          "outcome does not depend on the machine's load)")
    p.add_argument("--logs", metavar="DIR", help="keep the node logs and the plant host's recording here")
    p.add_argument("--loop-qos", choices=("reliable", "best_effort"), default="reliable",
                   help="the control loop's topics (node.loop_reliability of plant and controller)")
    p.set_defaults(func=cmd_twohost)


def cmd_twohost(args) -> int:
    """The plant on one network namespace, controller + selector on another (parkact_bringup.netns)."""
    from parkact_bringup.netns import NamespaceError, TwoHosts
    ok, why = TwoHosts.available()
    if not ok:
        return fail(f"twohost: not possible on this machine: {why}", 4)
    try:
        with TwoHosts() as net:
            env = dict(os.environ, **net.env(net.ctl))
            cmd = [*net.ctl.prefix(), sys.executable, "-m", "parkact_bringup.twohost_ros", str(net.plant.pid),
                   str(net.ctl.pid)]
            cmd += ["--skip-demo"] if args.skip_demo else []
            cmd += ["--realtime"] if args.realtime else []
            cmd += ["--logs", args.logs] if args.logs else []
            cmd += ["--loop-qos", args.loop_qos]
            print(f"parkact: hosts up: plant {net.plant.address} ({net.plant.device}) <-> "
                  f"controller+selector {net.ctl.address} ({net.ctl.device})", file=sys.stderr, flush=True)
            proc = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, text=True)
    except NamespaceError as exc:
        return fail(f"twohost: {exc}", 4)
    try:
        result = json.loads(proc.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        return fail(f"twohost: the run inside the namespaces gave no result (exit {proc.returncode})", 1)
    if args.json:
        print(json.dumps(result))
    else:
        print_result(result)
    return 0 if result["ok"] else 1


def print_result(result: dict) -> None:
    d = result.get("demo")
    if d:
        print(f"demo across the link: {'ok' if d['ok'] else 'FAILED'}: not-P at {d['reached_not_p_at_s']} s, "
              f"ends {d['final_state']} with the cable at {d['final_cable_m'] * 1e3:.2f} mm "
              f"({d['wall_s']:.1f} s wall)")
    if "error" in result:
        print(f"parkact: twohost: {result['error']} (logs in {result['logs']})", file=sys.stderr)
    p = result.get("partition", {})
    if not p:
        return

    def ms(key):
        v = p.get(key)
        return "-" if v is None else f"{v * 1e3:.0f} ms"
    print(f"link cut mid-shift at {p.get('cable_at_cut_m', float('nan')) * 1e3:.2f} mm:\n"
          f"  controller: {p.get('controller_state')} MEASUREMENT_TIMEOUT after {ms('controller_detect_s')} "
          f"(wall), command {p.get('controller_voltage_v', float('nan')):.1f} V\n"
          f"  plant: motor stopped {ms('plant_stopped_after_last_command_s')} after the last command "
          f"(watchdog {ms('plant_watchdog_s')}), bridge open after {ms('plant_bridge_open_after_s')} "
          f"of an outage of {ms('plant_outage_s')} on its clock; "
          f"cable {p.get('cable_travel_after_stop_m', float('nan')) * 1e3:.2f} mm further\n"
          f"  loop QoS {p.get('loop_reliability')}: {p.get('plant_stale_commands', '-')} stale commands ignored by the plant\n"
          f"  link up: plant seen again in {p.get('rediscovery_s', float('nan')):.2f} s; reset; not-P reached "
          f"again: {'yes' if p.get('recovered') else 'NO'}\n"
          f"{'ok' if p.get('ok') else 'FAILED'}")
