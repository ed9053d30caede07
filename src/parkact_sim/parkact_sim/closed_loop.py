"""Closed loop of the plant core and the controller core, without ROS.

The same loop the ROS nodes run in lockstep (sample at the end of period k, compute, apply
over period k+1; or, ``command_delay_periods=1``, over period k+2, as a free-running plant in
real time or the rig's MCU applies it), at Python speed: for tests, tuning and benchmarks. The plant is behind the
same MCU behaviour as the plant node's (:class:`parkact_plant.driver.PlantDriver`: the command
watchdog), so a ``kill`` event (the controller stops answering) meets the same watchdog.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from parkact_common.codes import Gear, State
from parkact_controller.actuator import ActuatorController, Command
from parkact_plant.driver import PlantDriver
from parkact_plant.params import WatchdogParams, load_plant_node_params
from parkact_plant.plant import Plant

FIELDS = ("t", "cable", "runner", "current", "current_meas", "position_meas", "voltage_cmd", "enable",
          "state", "faults", "latched", "speed", "supply_meas")


@dataclass(frozen=True)
class Event:
    """A timed scenario action: ``gear`` (a Gear), ``fault`` (a plant Fault), ``supply`` (the
    vehicle's supply from then on, V), ``reset``, ``kill`` (the controller stops: no command
    from then on), or ``vehicle`` (the signals the selector's interlocks judge: over the stack
    only)."""

    t_s: float
    kind: str
    value: object = 0
    ramp_s: float = 0.0          # ``supply``: reach the value over this long (0: a step)


@dataclass
class Trajectory:
    data: dict = field(default_factory=dict)
    events: list = field(default_factory=list)      # (t, text)

    def __getitem__(self, key) -> np.ndarray:
        return self.data[key]

    def __len__(self):
        return len(self.data["t"])


class ClosedLoop:
    def __init__(self, plant: Plant, controller: ActuatorController, period_s: float | None = None,
                 watchdog: WatchdogParams | None = None, command_delay_periods: int = 0):
        if command_delay_periods not in (0, 1):
            raise ValueError(f"command_delay_periods must be 0 (lockstep) or 1 (real time), "
                             f"not {command_delay_periods!r}")
        self.plant = plant
        # 0: lockstep (the plant steps on the command answering its sample). 1: a free-running
        # plant (real time, the rig's MCU) ticks on its own clock with the command it has, the one
        # answering the previous sample
        self.command_delay_periods = command_delay_periods
        self._held: tuple[float, bool, bool] | None = None
        self.controller = controller
        self.period_s = period_s or controller.p.control_period_s
        self.driver = PlantDriver(plant, watchdog or load_plant_node_params().watchdog)
        self.controller_alive = True
        self.link_stalled_until_s = -float("inf")   # commands computed before then never arrive
        self.t_s = 0.0
        self._meas = plant.read()
        self._rows: list[tuple] = []
        self.log: list[tuple[float, str]] = []

    def apply(self, ev: Event):
        if ev.kind == "gear":
            ok, why = self.controller.request(ev.value, self.t_s)
            self.log.append((self.t_s, f"request {Gear(ev.value).name}: {why}"))
        elif ev.kind == "fault":
            self.log.append((self.t_s, self.plant.inject(ev.value)))
        elif ev.kind == "supply":
            self.log.append((self.t_s, self.plant.ramp_supply(float(ev.value), ev.ramp_s)))
        elif ev.kind == "reset":
            self.log.append((self.t_s, self.controller.reset(self.t_s)[1]))
        elif ev.kind == "kill":
            self.controller_alive = False
            self.log.append((self.t_s, "controller killed"))
        elif ev.kind == "vehicle":
            raise ValueError("a vehicle event needs the selector's interlocks: run the scenario over the stack "
                             "(parkact sim), not on the closed-loop core")
        else:
            raise ValueError(f"unknown event kind {ev.kind!r}")

    def stall_link(self, duration_s: float) -> None:
        """The commands of the next ``duration_s`` are lost on their way (a host descheduled, a
        link stalled): the plant's watchdog meets the silence, the controller goes on sampling."""
        self.link_stalled_until_s = self.t_s + duration_s
        self.log.append((self.t_s, f"link stalled for {duration_s * 1e3:.0f} ms"))

    def _deliver(self, cmd) -> None:
        d = self.driver
        if self.command_delay_periods:
            if self._held is not None:
                d.command(*self._held)
            self._held = (cmd.voltage_v, cmd.enable, cmd.release_latch)
        else:
            d.command(cmd.voltage_v, cmd.enable, cmd.release_latch)

    def step(self):
        """One period; returns what the bridge got (the command, or the watchdog's brake/open)."""
        m = self._meas
        d = self.driver
        d.t_s = self.t_s
        if self.controller_alive:
            # (the sample says whether the watchdog held the bridge over the period it closed)
            cmd = self.controller.update(self.t_s, m.position_m, self.t_s, m.current_a, self.t_s, m.supply_v,
                                         d.watchdog_holds)
            if self.t_s >= self.link_stalled_until_s - 1e-12:
                self._deliver(cmd)
        voltage_v, enable, _ = d.bridge_input()
        self._meas, _ = d.advance(self.period_s)
        self.t_s += self.period_s
        tr = self._meas.truth
        st = self.controller.status
        self._rows.append((self.t_s, tr.cable_position_m, tr.drive_runner_position_m, tr.motor_current_a,
                           self._meas.current_a, self._meas.position_m, voltage_v, enable,
                           int(st.state), int(st.faults), tr.latched, tr.motor_speed_rad_s, self._meas.supply_v))
        return Command(voltage_v, enable)

    def run(self, duration_s: float, events=(), until=None) -> Trajectory:
        """Run for ``duration_s`` (or until ``until(self)`` is true), applying timed events."""
        pending = sorted(events, key=lambda e: e.t_s)
        t_end = self.t_s + duration_s
        while self.t_s < t_end - 1e-12:
            while pending and pending[0].t_s <= self.t_s + 1e-12:
                self.apply(pending.pop(0))
            self.step()
            if until is not None and until(self):
                break
        return self.trajectory()

    def trajectory(self) -> Trajectory:
        cols = list(zip(*self._rows)) if self._rows else [[] for _ in FIELDS]
        return Trajectory({k: np.asarray(v) for k, v in zip(FIELDS, cols)},
                          self.log + list(self.controller.events))


def driven(tr: Trajectory) -> np.ndarray:
    """Per period: the motor driven (bridge on with a voltage). A braking bridge (on, 0 V) and
    an open one are both "motor off": neither puts energy in."""
    return tr["enable"].astype(bool) & (tr["voltage_cmd"] != 0.0)


def ready_in(gear: Gear):
    """``until`` predicate: the controller reports READY in ``gear``."""
    def pred(loop: ClosedLoop) -> bool:
        st = loop.controller.status
        return st.state == State.READY and st.gear == gear and st.target_gear == gear
    return pred
