"""``parkact fault KIND``: a fault into a running simulated plant."""
from __future__ import annotations

from .common import fail


def add_parsers(sub) -> None:
    from parkact_sim.scenario import FAULT_NAMES
    p = sub.add_parser("fault", help="inject a fault into a running simulated plant")
    p.add_argument("kind", help=", ".join(FAULT_NAMES))
    p.add_argument("--timeout", type=float, default=5.0)
    p.set_defaults(func=cmd_fault)


def cmd_fault(args) -> int:
    from parkact_sim.scenario import FAULT_NAMES
    if args.kind not in FAULT_NAMES:
        return fail(f"unknown fault {args.kind!r}; known: {', '.join(FAULT_NAMES)}")
    from parkact_bringup.client_ros import inject_fault
    ok, message = inject_fault(int(FAULT_NAMES[args.kind]), args.timeout)
    if ok is None:
        return fail(message, 1)
    print(message)
    return 0 if ok else 1
