"""What the rig's MCU does around the actuator, without ROS: the command watchdog and the
timed faults of a simulation, applied to a :class:`~parkact_plant.plant.Plant`.

The plant node (lockstep or real time), the closed-loop core and the fault matrix drive the
plant through this one :class:`PlantDriver`, so the watchdog a killed controller meets is the
same everywhere:

- a command is taken as it comes (:meth:`PlantDriver.command`); a NaN, infinite or
  out-of-supply one is refused (bridge off) with the reason;
- no command for ``command_timeout_s`` of plant time: the MCU stops driving the motor. ``brake``
  shorts the armature for ``brake_s`` (the MCU is alive: it runs this watchdog), then opens the
  bridge; ``open`` opens it at once (what the BTS7960's pull-downs do when the MCU stops);
- a fault scheduled for plant time t is injected at the first period that starts at or after t
  (a scenario hands its faults over before the run: a lockstep run repeats exactly).
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass, field

from .params import WatchdogParams
from .plant import Fault, Plant, StepResult, check_supply, command_error

@dataclass
class DriverEvent:
    """Something the driver did that its user may want to log: ``kind`` is ``fault``, ``supply``,
    ``watchdog`` (commands stopped), ``commands`` (they came back) or ``bad_command``."""

    t_s: float
    kind: str
    text: str


@dataclass
class PlantDriver:
    """A :class:`Plant` behind the MCU's command handling; the plant time is ``t_s``."""

    plant: Plant
    watchdog: WatchdogParams
    t_s: float = 0.0
    voltage_v: float = 0.0
    enable: bool = False
    release_latch: bool = False
    last_command_t_s: float | None = None
    bad_commands: int = 0
    _faults: list = field(default_factory=list)      # sorted (t_s, fault)
    _supply: list = field(default_factory=list)      # sorted (t_s, voltage_v, ramp_s)
    _fresh: bool = True
    watchdog_trips: int = 0                          # times the command watchdog took the bridge

    def command(self, voltage_v: float, enable: bool, release_latch: bool = False) -> str | None:
        """Take a command at the current plant time; None, or why it was refused (bridge off).
        ``release_latch`` is taken even with a refused voltage: it is the fail-safe."""
        # within the supply the bridge has now (16 V from a charging system), never refused
        # within the nominal (a 9 V cold start: the bridge gives what it has); a command a
        # little beyond is the full duty (the controller's measured supply reads high)
        b = self.plant.params.bridge
        error = command_error(voltage_v, enable, max(b.supply_voltage_v, self.plant.supply_voltage_v),
                              b.command_tolerance_frac)
        if error:
            self.bad_commands += 1
            voltage_v, enable = 0.0, False
        self.voltage_v, self.enable, self.release_latch = float(voltage_v), bool(enable), bool(release_latch)
        self.last_command_t_s = self.t_s
        return error

    def schedule_fault(self, at_s: float, fault: int) -> str:
        """Inject ``fault`` at plant time ``at_s`` (now if that has passed). Scheduling the same
        fault for the same time again changes nothing (a request asked again after its answer
        was lost). Returns what was done; ValueError for an unknown fault."""
        fault = Fault(fault)
        if at_s <= self.t_s:
            return self.plant.inject(fault)
        if (at_s, int(fault)) not in self._faults:
            bisect.insort(self._faults, (at_s, int(fault)))
        return f"{fault.name.lower()} scheduled at t={at_s:.4f} s"

    def schedule_supply(self, at_s: float, voltage_v: float, ramp_s: float = 0.0) -> str:
        """The supply to ``voltage_v`` (over ``ramp_s``) at plant time ``at_s`` (now if that has
        passed); idempotent like :meth:`schedule_fault`. ValueError for a bad voltage or ramp."""
        check_supply(voltage_v, ramp_s)             # now: a refusal comes back at once
        if at_s <= self.t_s:
            return self.plant.ramp_supply(voltage_v, ramp_s)
        item = (at_s, float(voltage_v), float(ramp_s))
        if item not in self._supply:
            bisect.insort(self._supply, item)
        return f"supply {voltage_v:.2f} V (ramp {ramp_s:g} s) scheduled at t={at_s:.4f} s"

    @property
    def command_age_s(self) -> float:
        """Plant time since the last command (inf before the first)."""
        return float("inf") if self.last_command_t_s is None else max(0.0, self.t_s - self.last_command_t_s)

    @property
    def watchdog_holds(self) -> bool:
        """The command watchdog held the bridge (braking or open) over the last period: the
        sample it gave is not the last command's doing (``Current.watchdog_tripped``)."""
        return not self._fresh

    def bridge_input(self) -> tuple[float, bool, str]:
        """The voltage and enable the bridge gets now, and why: ``command``, ``brake``, ``open``.
        (The latch's release is held past the watchdog: a released spring cannot be caught again
        by powering the magnet, and one asked to let go must not be held by a silent controller.)"""
        age = self.command_age_s
        w = self.watchdog
        if self.last_command_t_s is None or age <= w.command_timeout_s + 1e-9:
            return self.voltage_v, self.enable, "command"
        if w.reaction == "brake" and age - w.command_timeout_s < w.brake_s - 1e-9:
            return 0.0, True, "brake"
        return 0.0, False, "open"

    def advance(self, period_s: float) -> tuple[StepResult, list[DriverEvent]]:
        """One period: the due faults, the watchdog, the plant's step; returns its result and
        what happened on the way."""
        events = []
        while self._faults and self._faults[0][0] <= self.t_s + 1e-9:
            _, fault = self._faults.pop(0)
            events.append(DriverEvent(self.t_s, "fault", self.plant.inject(fault)))
        while self._supply and self._supply[0][0] <= self.t_s + 1e-9:
            _, voltage_v, ramp_s = self._supply.pop(0)
            events.append(DriverEvent(self.t_s, "supply", self.plant.ramp_supply(voltage_v, ramp_s)))
        voltage_v, enable, why = self.bridge_input()
        fresh = why == "command"
        if fresh != self._fresh:
            self._fresh = fresh
            self.watchdog_trips += not fresh
            events.append(DriverEvent(self.t_s, "commands", f"commands again at t={self.t_s:.3f} s: the bridge "
                                      "follows them") if fresh else
                          DriverEvent(self.t_s, "watchdog", f"command watchdog: no command for "
                                      f"{self.watchdog.command_timeout_s * 1e3:.0f} ms at t={self.t_s:.3f} s: "
                                      f"bridge {self.watchdog.reaction}"))
        out = self.plant.step(period_s, voltage_v, enable, self.release_latch)
        self.t_s = round(self.t_s + period_s, 9)
        return out, events

    def catch_up(self, periods: int, period_s: float) -> list[DriverEvent]:
        """Periods a free-running loop could not run (its process was off the CPU) still passed
        for the actuator: integrate them with the command held, through the watchdog, as the
        world would, so the plant's time and state agree with the stamps of what it says next."""
        events = []
        for _ in range(max(0, periods)):
            events += self.advance(period_s)[1]
        return events
