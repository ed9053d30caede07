"""``parkact``: everything a user does with the stack here (run, shift, fault, record, ...).

One module per verb (``sim``, ``up``, ``shift``, ``fault``, ``bag``, ``faults``, ``soak``,
``twohost``, ``bench``, ``tune``, ``identify``, ``rig``, ``sweep``): each parses its options, calls a library and formats the
answer. Each command's ``--help`` says what it does.
"""
from __future__ import annotations

import argparse
import signal
import sys

from . import bag, bench, can_shifter, fault, faults, identify, rig, shift, sim, soak, sweep, tune, twohost, up

VERBS = (sim, up, shift, fault, bag, faults, soak, twohost, bench, tune, identify, rig, sweep, can_shifter)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="parkact", description="Shift-by-wire park actuator: simulate, run, test.")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for verb in VERBS:
        verb.add_parsers(sub)
    return ap


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    # before any verb loads numpy or scipy: identification and sweeps beside a real-time stack
    # ran 4.5x slower on two BLAS threads (parkact_common.blas)
    from parkact_common.blas import one_blas_thread
    one_blas_thread()
    if argv[:1] == ["mcu-emulator"]:
        # its own command line, options and all (argparse's REMAINDER drops a leading --help)
        from parkact_plant.mcu_emulator import main as emulator_main
        return emulator_main(argv[1:], prog="parkact mcu-emulator")
    args = build_parser().parse_args(argv)
    # the CLI's own participants (scenario runner, probes, benches' floors) and every process it
    # starts run Fast DDS as the nodes do (parkact_ros.node_main.use_parkact_middleware)
    from parkact_ros.node_main import stop_signals_interrupt, use_parkact_middleware
    use_parkact_middleware()
    # SIGTERM and SIGHUP stop a command as Ctrl-C does, so every verb's cleanup (its nodes, its
    # floors' and benches' processes) runs whichever signal a user or a service manager sends
    with stop_signals_interrupt() as signalled:
        try:
            return args.func(args)
        except KeyboardInterrupt:
            return 128 + (signalled[0] if signalled else signal.SIGINT)
        except RuntimeError:
            # the KeyboardInterrupt of a stop signal that came while rclpy was calling back
            # into Python surfaces as pybind11's RuntimeError (node_main.stop_signals_interrupt)
            if signalled:
                return 128 + signalled[0]
            raise


if __name__ == "__main__":
    sys.exit(main())
