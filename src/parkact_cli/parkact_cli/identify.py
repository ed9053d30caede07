"""``parkact identify`` and ``parkact validate``: the plant's parameters from recordings, and the
model checked against one."""
from __future__ import annotations

import json
from pathlib import Path

from .common import fail


def add_parsers(sub) -> None:
    p = sub.add_parser("identify", help="estimate plant parameters from recordings (MCAP or CSV), with 95 %% intervals")
    p.add_argument("recordings", nargs="+", metavar="RECORDING", help="MCAP (parkact sim/record) or CSV (time_s, "
                   "voltage_v, current_a, position_m[, enable, supply_v])")
    p.add_argument("--params", action="append", default=[], metavar="BASE.yaml",
                   help="plant parameter file(s) over config/plant.yaml: the base values and what stays fixed")
    p.add_argument("--free", metavar="NAMES", help="comma-separated parameters to fit (default: config/identify.yaml)")
    p.add_argument("--out", metavar="PRESET.yaml", help="write the identified values as a parameter file (--params takes it)")
    p.add_argument("--plot", metavar="PNG", help="recorded against simulated, before and after")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_identify)
    p = sub.add_parser("validate", help="re-simulate a recording's commands through the model: NRMSE per signal and phase")
    p.add_argument("recording", metavar="RECORDING")
    p.add_argument("--params", action="append", default=[], metavar="PRESET.yaml")
    p.add_argument("--plot", metavar="PNG")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_validate)


def load_runs(path: str):
    """RunData (one per unbroken stretch) from an MCAP or CSV path, and a note."""
    from parkact_sim.run_data import RunDataError, from_csv
    if not Path(path).is_file():
        raise RunDataError(f"{path}: no such file")
    if path.lower().endswith(".csv"):
        return [from_csv(path)], ""
    from parkact_bag.run_input import run_from_bag
    return run_from_bag(path)


def cmd_identify(args) -> int:
    import yaml

    from parkact_common.params_io import ParameterError
    from parkact_sim import identify as idf
    from parkact_sim.run_data import RunDataError
    try:
        runs = []
        for path in args.recordings:
            got, note = load_runs(path)
            if note and not args.json:
                print(f"parkact: {path}: {note}")
            runs += got
        base = idf.base_params(args.params)
        free = [n.strip() for n in args.free.split(",") if n.strip()] if args.free else None
        res = idf.identify(runs, base, free)
    except (RunDataError, ParameterError, FileNotFoundError) as exc:
        return fail(str(exc))
    if args.out:
        Path(args.out).write_text("# parkact identify " + " ".join(args.recordings) + "\n"
                                  + yaml.safe_dump(res.preset(), sort_keys=False))
    if args.plot:
        from parkact_sim.plot import write_fit_plot
        m_before = idf.Model(runs[0], base, idf.load_settings())
        write_fit_plot(runs[0].t_s, runs[0].position_m, runs[0].voltage_v, runs[0].current_a,
                       {"base model": m_before.simulate({}), "identified": m_before.simulate(res.values())},
                       args.plot, f"parkact identify {Path(args.recordings[0]).name}")
    if args.json:
        print(json.dumps(res.as_json()))
        return 0
    print(f"{'parameter':24s} {'base':>11s} {'estimate':>11s}  95 % interval")
    for e in res.estimates:
        if e.identified:
            print(f"{e.name:24s} {e.base:11.4g} {e.value:11.4g}  [{e.ci95[0]:.4g}, {e.ci95[1]:.4g}]")
        else:
            print(f"{e.name:24s} {e.base:11.4g} {'unidentified':>11s}  {e.note}")
    for w in res.warnings:
        print(f"warning: {w}")
    print("NRMSE before -> after: " + ", ".join(f"{k} {res.nrmse_before[k] * 100:.2f} % -> {res.nrmse_after[k] * 100:.2f} %"
                                                 for k in res.nrmse_after))
    print(f"{res.evaluations} model runs in {res.seconds:.1f} s"
          + (f"; preset written to {args.out}" if args.out else "") + (f"; plot {args.plot}" if args.plot else ""))
    return 0


def cmd_validate(args) -> int:
    from parkact_common.params_io import ParameterError
    from parkact_sim import identify as idf
    from parkact_sim.run_data import RunDataError
    from parkact_sim.validate import validate
    try:
        runs, note = load_runs(args.recording)
        run = max(runs, key=len)
        if len(runs) > 1:
            note += f"; validated on the longest, {run.source}"
        res = validate(run, idf.base_params(args.params))
    except (RunDataError, ParameterError, FileNotFoundError) as exc:
        return fail(str(exc))
    sim = res.pop("simulated")
    if args.plot:
        from parkact_sim.plot import write_fit_plot
        write_fit_plot(run.t_s, run.position_m, run.voltage_v, run.current_a,
                       {"model": (sim["position"], sim["current"])}, args.plot,
                       f"parkact validate {Path(args.recording).name}")
    if args.json:
        print(json.dumps(res))
    else:
        if note:
            print(f"parkact: {note}")
        for n, v in res["nrmse"].items():
            print(f"{n:9s} NRMSE {v * 100:6.2f} %  (limit {res['limits'][n] * 100:.0f} %): "
                  f"{'pass' if res['passed'][n] else 'FAIL'}")
        print(f"{'phase':6s} {'from s':>8s} {'to s':>8s} {'position':>9s} {'current':>9s}")
        for p in res["phases"]:
            print(f"{p['phase']:6s} {p['start_s']:8.3f} {p['end_s']:8.3f} {p['position_nrmse'] * 100:8.2f}% "
                  f"{p['current_nrmse'] * 100:8.2f}%")
    return 0 if res["ok"] else 1
