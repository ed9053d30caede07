"""``parkact shift {P,notP}``: the Shift action against a running stack."""
from __future__ import annotations

from .common import fail, gear_name


def add_parsers(sub) -> None:
    p = sub.add_parser("shift", help="ask a running stack to shift; print the result")
    p.add_argument("gear", help="P or notP")
    p.add_argument("--timeout", type=float, default=15.0)
    p.set_defaults(func=cmd_shift)


def cmd_shift(args) -> int:
    from parkact_common.codes import parse_gear
    try:
        gear = parse_gear(args.gear)
    except ValueError as exc:
        return fail(str(exc))
    from parkact_bringup.client_ros import shift
    r = shift(int(gear), args.timeout)
    if r.answer == "rejected":
        return fail(f"shift goal rejected: {r.message}", 1)
    if r.answer != "done":
        return fail(r.message, 1)
    # (NaN: the selector saw none of the shift's statuses, only the gear reached after it)
    took = "shift time unknown" if r.duration_s != r.duration_s else f"{r.duration_s:.3f} s"
    print(f"{'ok' if r.success else 'FAILED'}: {r.message}; gear {gear_name(r.gear)}, "
          f"position {r.position_m * 1e3:.3f} mm, {took}")
    return 0 if r.success else 1
