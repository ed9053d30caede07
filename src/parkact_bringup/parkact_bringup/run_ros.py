"""Run one scenario on the three node processes: what ``parkact sim`` / ``demo`` do, as a library.

``python -m parkact_bringup.run_ros --scenario NAME [--record FILE] [--realtime]`` runs it in a
process of its own and prints the :class:`SimResult` as JSON (a benchmark's way in).
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from parkact_ros.node_main import ros_session, stop_signals_interrupt
from parkact_sim.scenario import Scenario, ScenarioError, load_scenario


@dataclass
class SimResult:
    """One run: its phases, the ground-truth trace (columns of ``TRACE_FIELDS``), the events."""

    scenario: str
    timing: str
    sim_s: float
    wall_s: float
    phases: list[dict]
    record: str | None
    node_exit_codes: dict[str, int]
    trace: dict = field(repr=False, default_factory=dict)
    log: list = field(repr=False, default_factory=list)
    interrupted: bool = False
    #: faults latched before the scenario injected any (:meth:`ScenarioRunner.unprovoked_faults`)
    unprovoked_faults: list = field(default_factory=list)

    @property
    def nodes_ok(self) -> bool:
        return all(c in (0, -signal.SIGINT) for c in self.node_exit_codes.values())

    @property
    def clean(self) -> bool:
        """Every node ended well and no fault latched that the scenario did not inject."""
        return self.nodes_ok and not self.unprovoked_faults

    def summary(self) -> dict:
        """The JSON-able part (no trace)."""
        d = asdict(self)
        d.pop("trace")
        d.pop("log")
        return d


class RunError(RuntimeError):
    """The stack did not come up or the run did not finish; carries the nodes' log tails."""


def run_scenario(sc: Scenario, timing: str = "lockstep", extra_params: dict | None = None,
                 record: str | None = None, progress=None, real_time_factor: float | None = None,
                 rig_port: str | None = None, foxglove_port: int | None = None) -> SimResult:
    """Start the nodes (and the recorder, with ``record``), run ``sc``, stop everything.

    ``real_time_factor`` paces lockstep (0: as fast as it can; None: the parameter files', 1.0
    as shipped). rclpy is initialised here unless the caller did. ``progress(runner)`` is called every 0.25 s of sim time.
    Raises :class:`RunError` when the stack fails; SIGINT/SIGTERM end the run early
    (``interrupted``), every node process stopped either way."""
    with ros_session():
        return _run(sc, timing, extra_params, record, progress, real_time_factor, rig_port, foxglove_port)


def _run(sc, timing, extra_params, record, progress, real_time_factor, rig_port=None, foxglove_port=None) -> SimResult:
    from .lifecycle import LifecycleError
    from .scenario_node import ScenarioRunner
    from .stack import AnotherStackError, Stack
    if rig_port:
        timing = "realtime"
        if sc.plant:
            raise RunError(f"scenario {sc.name} sets plant parameters ({', '.join(sc.plant)}): a rig has its own")
    if sc.params:          # the scenario's own parameter files first, then the command line's
        extra_params = {n: [*sc.params, *(extra_params or {}).get(n, [])] for n in ("plant", "controller", "selector")}
    stack = Stack(timing=timing, overrides={"plant": sc.plant, "controller": sc.controller},
                  extra_params=extra_params, record=record, real_time_factor=real_time_factor, rig_port=rig_port,
                  foxglove_port=foxglove_port)
    runner = None
    interrupted = False

    wall0 = time.monotonic()
    failed = None
    with stop_signals_interrupt() as signalled:
        try:
            stack.start()
            runner = ScenarioRunner(sc.events, sc.duration_s, wall_clock=timing == "realtime", rig=bool(rig_port))
            runner.wait_ready(stack, recorder=bool(record))
            stack.check_alive()
            runner.run(progress=progress)
        except KeyboardInterrupt:
            interrupted = True
        except (TimeoutError, RuntimeError, FileNotFoundError, LifecycleError) as exc:
            # the KeyboardInterrupt of a stop signal that came while rclpy was calling back into
            # Python reaches here as pybind11's RuntimeError ("Unable to convert call argument")
            if signalled:
                interrupted = True
            else:
                failed = exc
        finally:
            wall = time.monotonic() - wall0
            codes = stack.stop()                  # whatever happened, no node process outlives the run
    if isinstance(failed, AnotherStackError):
        said = str(failed)
        # what the recorder took before the refusal is the other stack's traffic, not this run's
        if record is not None and Path(record).exists():
            Path(record).unlink()
            said += f"\n(the recording begun, {record}, held only the other stack's topics: deleted)"
        raise RunError(said)
    if failed is not None:
        tails = "\n".join(f"--- {n} log (tail) ---\n{t[-1500:]}" for n, t in stack.logs().items() if t.strip())
        raise RunError(f"{failed}\n{tails}")
    if runner is None:
        return SimResult(sc.name, timing, 0.0, wall, [], record, codes, interrupted=True)
    res = SimResult(sc.name, timing, runner.t_s, wall, runner.phases(), record, codes, runner.trace_array(),
                    list(runner.log), interrupted, runner.unprovoked_faults())
    runner.destroy_node()
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m parkact_bringup.run_ros", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--record")
    ap.add_argument("--realtime", action="store_true")
    ap.add_argument("--rtf", type=float, help="lockstep real-time factor (0: unpaced)")
    args = ap.parse_args(argv)
    from parkact_common.parent import die_with_parent
    die_with_parent()                         # started by a command: ends with it
    try:
        sc = load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"run: {exc}", file=sys.stderr)
        return 2
    try:
        res = run_scenario(sc, "realtime" if args.realtime else "lockstep", record=args.record, real_time_factor=args.rtf)
    except RunError as exc:
        print(f"run: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(res.summary()))
    return 0 if res.clean and not res.interrupted else 1


if __name__ == "__main__":
    sys.exit(main())
