"""``parkact can-shifter``: a virtual shifter and vehicle ECU on the CAN bus, to drive the stack
by hand through ``can_bridge`` (:mod:`parkact_selector.virtual_ecu`: the commands, one a line
on stdin, and the frames).

It prints each change of the actuator's ``ACTUATOR_STATUS``. ``quit`` (or the end of stdin)
stops it.
"""
from __future__ import annotations

import queue
import sys
import threading
import time


def add_parsers(sub) -> None:
    p = sub.add_parser("can-shifter", help="a virtual shifter and vehicle ECU on CAN (keys on stdin)")
    p.add_argument("--interface", default=None, help="python-can interface (default: config/can_bridge.yaml)")
    p.add_argument("--channel", default=None)
    p.add_argument("--port", type=int, default=None, help="udp_multicast port")
    p.add_argument("--gear", default="P", choices=["D", "N", "P", "R", "notP"])
    p.add_argument("--brake", action="store_true", help="start with the brake pressed")
    p.add_argument("--speed", type=float, default=0.0, help="km/h, + forward")
    p.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0: at quit/EOF)")
    p.add_argument("--scenario", metavar="NAME|FILE",
                   help="move the lever as the scenario's gear requests, at their times from the start, the brake "
                        "pressed; stop at its duration (unless --duration); stdin still works")
    p.add_argument("--wait-for-gear", type=float, default=0.0, metavar="S",
                   help="--scenario: as a driver who watches the gear display, move the lever again only once "
                        "ACTUATOR_STATUS shows the gear last asked for (READY), or S seconds after its time; "
                        "the rest of the scenario shifts by the wait (0: the scenario's times alone)")
    p.add_argument("--fifo-priority", type=int, default=None, metavar="N",
                   help="SCHED_FIFO priority where permitted, 0: normal (default: config/can_shifter.yaml)")
    p.set_defaults(func=cmd_can_shifter)


def _script(name: str) -> tuple[list[tuple[float, str]], float]:
    """(time s, lever command) of a scenario's gear requests, and its duration."""
    from parkact_sim.scenario import load_scenario
    from parkact_selector.virtual_ecu import GEARS
    sc = load_scenario(name)
    key = {v: k for k, v in GEARS.items()}
    return [(e.t_s, key[int(e.value)]) for e in sc.events if e.kind == "gear"], sc.duration_s


class _DisplayWatch:
    """When the next scripted lever move may go: at its time (shifted by the waits before it)
    and, with ``wait_s`` > 0, once the status frame shows the gear last asked for READY, or
    ``wait_s`` after its time (then it says so and moves on). ``delay_s``: the waits of the moves
    made; ``waited_s`` adds the one going on (the scenario's end shifts by both)."""

    def __init__(self, wait_s: float):
        from parkact_common.codes import State
        from parkact_selector.virtual_ecu import GEARS
        self.wait_s = wait_s
        self.delay_s = 0.0
        self._waiting_s = 0.0                   # the wait going on, not yet in delay_s
        self._gear: int | None = None
        self._gears, self._ready = GEARS, int(State.READY)

    def asked(self, key: str) -> None:
        self._gear = self._gears.get(key) if self.wait_s > 0 else None

    @property
    def waited_s(self) -> float:
        """The waits so far, the one going on included: what the scenario's end shifts by."""
        return self.delay_s + self._waiting_s

    def may_move(self, now_s: float, due_s: float, status) -> bool:
        due_s += self.delay_s
        if now_s < due_s:
            return False
        if self._gear is None:
            return True
        shown = status is not None and status.state == self._ready and status.gear == self._gear
        if not shown and now_s - due_s < self.wait_s:
            # (a stack slower than the scenario's times: the run ended while the display was
            # still awaited, and the moves left were never made)
            self._waiting_s = now_s - due_s
            return False
        if not shown:
            print(f"can-shifter: the display did not show gear {self._gear} within {self.wait_s:g} s: moving on",
                  flush=True)
        self.delay_s += now_s - due_s
        self._waiting_s = 0.0
        self._gear = None
        return True


def _defaults(args):
    from parkact_common.config import config_path
    from parkact_common.params_io import load_params
    raw = load_params([config_path("can_bridge.yaml")], "can_bridge")
    return (args.interface or raw["interface"], args.channel or str(raw["channel"]),
            args.port or int(raw["port"]))


def _fifo_priority(args) -> int:
    import yaml

    from parkact_common.config import config_path
    priority = args.fifo_priority
    if priority is None:
        priority = int(yaml.safe_load(config_path("can_shifter.yaml").read_text())["fifo_priority"])
    if not 0 <= priority <= 99:
        raise ValueError(f"fifo priority {priority}: one of 0 (normal) ... 99")
    return priority


def cmd_can_shifter(args) -> int:
    from parkact_common.deadline import set_fifo_priority
    from parkact_selector.can_codec import open_bus
    from parkact_selector.virtual_ecu import VirtualEcu
    from parkact_sim.scenario import ScenarioError
    interface, channel, port = _defaults(args)
    try:
        priority = _fifo_priority(args)
    except ValueError as exc:
        print(f"parkact can-shifter: {exc}", file=sys.stderr)
        return 2
    script, duration_s = [], args.duration
    if args.scenario:
        try:
            script, scenario_s = _script(args.scenario)
        except (OSError, ScenarioError) as exc:
            print(f"parkact can-shifter: {exc}", file=sys.stderr)
            return 2
        duration_s = duration_s or scenario_s
    try:
        bus = open_bus(interface, channel, port)
    except Exception as exc:
        print(f"parkact can-shifter: cannot open {interface} {channel}: {exc}", file=sys.stderr)
        return 2
    ecu = VirtualEcu(bus, args.gear, args.brake or bool(args.scenario), args.speed)
    lines: queue.Queue = queue.Queue()
    # the end of stdin quits, unless a scenario drives the lever (it runs to its end)
    threading.Thread(target=lambda: [lines.put(x.strip()) for x in sys.stdin] + ([] if args.scenario else [lines.put("quit")]),
                     daemon=True).start()
    scheduling = set_fifo_priority(priority)     # (once the stdin thread runs: every thread)
    t0 = time.monotonic()
    print(f"can-shifter on {interface} {channel}: lever {args.gear}, brake {'on' if ecu.signals['BrakePressed'] else 'off'}, "
          f"{args.speed:g} km/h; {scheduling}", flush=True)
    pacer = _DisplayWatch(args.wait_for_gear)
    try:
        while duration_s <= 0 or time.monotonic() - t0 < duration_s + pacer.waited_s:
            try:
                cmd = lines.get_nowait()
            except queue.Empty:
                cmd = None
                if script and pacer.may_move(time.monotonic(), t0 + script[0][0], ecu.status):
                    cmd = script.pop(0)[1]
                    pacer.asked(cmd)
            if cmd:
                if cmd == "quit":
                    break
                try:
                    ecu.command(cmd)
                    print(f"can-shifter: {cmd}", flush=True)
                except ValueError as exc:
                    print(f"can-shifter: {exc}", flush=True)
            now = time.monotonic()
            babbling = ecu.babble
            ecu.poll(now)
            if babbling and not ecu.babble:
                # (its end, to wait on: on a busy machine 300 frames "at 1 kHz" took seconds)
                print(f"can-shifter: babble done, {ecu.sent['spoiled']} spoiled frames sent in all", flush=True)
            s = ecu.receive(0.001 if ecu.babble else 0.002)
            if s is not None:
                print(f"status: gear {s.gear} state {s.state} faults {s.faults} position {s.position_mm:.3f} mm",
                      flush=True)
    finally:
        bus.shutdown()
    return 0
