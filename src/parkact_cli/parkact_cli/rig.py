"""``parkact mcu-emulator`` and ``parkact rig calibrate``: the real plant's tools."""
from __future__ import annotations

import argparse

from .common import fail


def add_parsers(sub) -> None:
    p = sub.add_parser("mcu-emulator", add_help=False,
                       help="the rig's MCU (its firmware) and actuator behind a pseudo-terminal (--help for more)")
    p.add_argument("rest", nargs=argparse.REMAINDER)       # (main() hands the command line over first)
    r = sub.add_parser("rig", help="the rig: calibrate its position sensor")
    rs = r.add_subparsers(dest="rig_command", required=True, metavar="ACTION")
    c = rs.add_parser("calibrate", help="record the pot's raw counts at the drive runner's two end points into "
                                        "a calibration file for the rig node (--params-file)",
                      description="Move the drive runner by hand (motor off) to each end point named in "
                                  "config/rig.yaml's calibration.pot (low_position_m, high_position_m) when asked; "
                                  "the rig node must be running (ros2 run parkact_plant rig). --at records one "
                                  "point without asking (scripts).")
    c.add_argument("--out", required=True, metavar="YAML", help="the calibration file to write (a rig parameter file)")
    c.add_argument("--at", choices=("low", "high"), action="append", help="record this point now, no prompt")
    c.add_argument("--seconds", type=float, default=0.5, help="average the counts over this long")
    c.set_defaults(func=cmd_calibrate)


def cmd_calibrate(args) -> int:
    from pathlib import Path

    import yaml

    from parkact_bringup.rig_ros import average_pot_counts
    from parkact_common.config import config_path
    from parkact_common.params_io import load_params
    out = Path(args.out)
    current = load_params([config_path("rig.yaml")] + ([out] if out.is_file() else []), "rig")
    pot = dict(current["calibration"]["pot"])
    for point in args.at or ("low", "high"):
        if not args.at:
            input(f"move the drive runner to its {point} end ({pot[point + '_position_m'] * 1e3:g} mm), "
                  "then press Enter: ")
        try:
            counts, n = average_pot_counts(args.seconds)
        except TimeoutError as exc:
            return fail(str(exc), 1)
        pot[point + "_counts"] = round(counts, 1)
        print(f"{point}: {counts:.1f} counts (mean of {n} samples) at {pot[point + '_position_m'] * 1e3:g} mm")
    if pot["low_counts"] == pot["high_counts"]:
        return fail("both points read the same counts: the runner did not move between them", 1)
    out.write_text(yaml.safe_dump({"rig": {"ros__parameters": {"calibration": {"pot": pot}}}}, sort_keys=False))
    print(f"written {out}: start the rig node with --ros-args --params-file config/rig.yaml --params-file {out}")
    return 0
