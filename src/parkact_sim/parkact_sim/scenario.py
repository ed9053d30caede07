"""Scenario files (``config/scenarios/*.yaml``): timed gear requests and faults, validated.

Format::

    description: text
    duration_s: 2.0
    plant: {...}          # optional overrides of config/plant.yaml (nested, as in the file)
    controller: {...}     # optional overrides of config/controller.yaml
    events:
      - {t: 0.4, gear: notP}        # P | notP
      - {t: 1.6, fault: power_loss} # power_loss, power_restore, position_sensor_open, ...
      - {t: 1.9, reset: true}       # clear the controller's latched faults
      - {t: 2.0, supply_v: 9.0, ramp_s: 0.5}   # the supply (V) from then on; ramp_s: linearly
      - {t: 0.3, vehicle: {speed_kph: 0.0, brake: true, ignition: true, invalid: [speed]}}

A ``vehicle`` event sets the signals the selector's interlocks judge (``/parkact/vehicle``,
sent at the vehicle's CAN cycle from then on; ``invalid`` flags signals as their sender's
invalid). A scenario with vehicle events sends its gear requests live, at their time: a request
handed over early for later would pass the interlocks unseen, and the selector refuses it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from parkact_common.codes import Gear, parse_gear
from parkact_common.config import config_path, resolve_config_file
from parkact_plant.plant import Fault

from .closed_loop import Event

FAULT_NAMES = {f.name.lower(): f for f in Fault}


class ScenarioError(ValueError):
    pass


@dataclass(frozen=True)
class VehicleSignals:
    """A ``vehicle`` event's signals (``parkact_msgs/VehicleState``)."""

    speed_kph: float
    brake: bool
    ignition: bool
    invalid: frozenset = frozenset()      # of "speed", "brake", "ignition"

    def describe(self) -> str:
        bad = f", invalid: {', '.join(sorted(self.invalid))}" if self.invalid else ""
        return (f"vehicle {self.speed_kph:g} km/h, brake {'on' if self.brake else 'off'}, "
                f"ignition {'on' if self.ignition else 'off'}{bad}")


def _vehicle(where: str, v) -> VehicleSignals:
    if not isinstance(v, dict) or not set(v) <= {"speed_kph", "brake", "ignition", "invalid"}:
        raise ScenarioError(f"{where}: vehicle takes speed_kph, brake, ignition and invalid, got {v!r}")
    speed = v.get("speed_kph", 0.0)
    if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not math.isfinite(speed) or abs(speed) > 300:
        raise ScenarioError(f"{where}: vehicle.speed_kph must be a number within +-300, got {speed!r}")
    for k in ("brake", "ignition"):
        if not isinstance(v.get(k, k == "ignition"), bool):
            raise ScenarioError(f"{where}: vehicle.{k} must be true or false, got {v[k]!r}")
    invalid = v.get("invalid", [])
    if not isinstance(invalid, list) or not set(invalid) <= {"speed", "brake", "ignition"}:
        raise ScenarioError(f"{where}: vehicle.invalid lists speed, brake, ignition, got {invalid!r}")
    return VehicleSignals(float(speed), v.get("brake", False), v.get("ignition", True), frozenset(invalid))


@dataclass
class Scenario:
    name: str
    path: Path
    description: str
    duration_s: float
    events: list[Event]
    plant: dict = field(default_factory=dict)
    controller: dict = field(default_factory=dict)
    #: parameter files for all three nodes (under config/, e.g. presets/prnd.yaml), before
    #: the overrides above and any --params
    params: list = field(default_factory=list)


def load_scenario(name_or_path: str) -> Scenario:
    try:
        path = resolve_config_file(name_or_path, "scenarios")
    except FileNotFoundError as exc:
        raise ScenarioError(f"scenario: {exc}") from None
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"scenario {path}: not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise ScenarioError(f"scenario {path}: cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        why = " ".join(str(getattr(exc, "problem", None) or exc).split())      # one line
        raise ScenarioError(f"scenario {path}: not valid YAML{where}: {why}") from None
    return parse_scenario(doc, path)


def _check_overrides(where: str, plant: dict, controller: dict, files=()):
    """The overrides as the nodes will read them: refused here, before any process starts.
    Returns the controller's parameters (their gears judge the scenario's requests)."""
    from parkact_common.params_io import ParameterError
    from parkact_controller.params import load_controller_params
    from parkact_plant.params import load_plant_params
    out = None
    for key, load, over in (("plant", load_plant_params, plant), ("controller", load_controller_params, controller)):
        try:
            out = load(files=list(files), overrides=over or None)
        except ParameterError as exc:
            raise ScenarioError(f"{where}: {key}: {exc}") from None
    return out


def parse_scenario(doc, path: Path = Path("<scenario>")) -> Scenario:
    where = f"scenario {path}"
    if not isinstance(doc, dict):
        raise ScenarioError(f"{where}: expected a mapping")
    unknown = set(doc) - {"description", "duration_s", "events", "plant", "controller", "params"}
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {', '.join(sorted(map(str, unknown)))}")
    dur = doc.get("duration_s")
    if isinstance(dur, bool) or not isinstance(dur, (int, float)) or not math.isfinite(dur) or not 0 < dur <= 3600:
        raise ScenarioError(f"{where}: duration_s must be a number in (0, 3600] s, got {dur!r}")
    events = []
    raw_events = doc.get("events") or []
    if not isinstance(raw_events, list):
        raise ScenarioError(f"{where}: events must be a list")
    for k, ev in enumerate(raw_events):
        if not isinstance(ev, dict) or "t" not in ev:
            raise ScenarioError(f"{where}: events[{k}] needs a time 't'")
        t = ev["t"]
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or not 0 <= t <= dur:
            raise ScenarioError(f"{where}: events[{k}].t must be within [0, duration_s], got {t!r}")
        kinds = set(ev) - {"t", "ramp_s"}
        if (len(kinds) != 1 or not kinds <= {"gear", "fault", "reset", "supply_v", "vehicle"}
                or ("ramp_s" in ev and "supply_v" not in ev)):
            raise ScenarioError(f"{where}: events[{k}] needs exactly one of gear, fault, reset, supply_v, vehicle "
                                "(ramp_s only with supply_v)")
        kind = kinds.pop()
        if kind == "gear":
            try:
                gear = parse_gear(ev["gear"])
            except ValueError as exc:
                raise ScenarioError(f"{where}: events[{k}]: {exc}") from None
            if gear == Gear.UNKNOWN:
                raise ScenarioError(f"{where}: events[{k}]: gear UNKNOWN cannot be requested")
            events.append(Event(float(t), "gear", int(gear)))
        elif kind == "fault":
            name = ev["fault"]
            if name not in FAULT_NAMES:
                raise ScenarioError(f"{where}: events[{k}]: unknown fault {name!r}; known: {', '.join(FAULT_NAMES)}")
            events.append(Event(float(t), "fault", int(FAULT_NAMES[name])))
        elif kind == "supply_v":
            v, ramp = ev["supply_v"], ev.get("ramp_s", 0.0)
            for name, x, hi in (("supply_v", v, 100.0), ("ramp_s", ramp, 3600.0)):
                if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or not 0 <= x <= hi:
                    raise ScenarioError(f"{where}: events[{k}].{name} must be a number in [0, {hi:g}], got {x!r}")
            events.append(Event(float(t), "supply", float(v), float(ramp)))
        elif kind == "vehicle":
            events.append(Event(float(t), "vehicle", _vehicle(f"{where}: events[{k}]", ev["vehicle"])))
        else:
            events.append(Event(float(t), "reset", 0))
    for key in ("plant", "controller"):
        if not isinstance(doc.get(key, {}) or {}, dict):
            raise ScenarioError(f"{where}: {key} must be a mapping of parameter overrides")
    files = doc.get("params") or []
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise ScenarioError(f"{where}: params must be a list of parameter files under config/")
    try:
        files = [config_path(f) for f in files]
    except FileNotFoundError as exc:
        raise ScenarioError(f"{where}: params: {exc}") from None
    ctl = _check_overrides(where, doc.get("plant") or {}, doc.get("controller") or {}, files)
    for ev in events:
        if ev.kind == "gear" and Gear(ev.value) not in ctl.gears:
            raise ScenarioError(f"{where}: gear {Gear(ev.value).name} is not one the actuator offers here "
                                f"({', '.join(g.name for g in ctl.gears)}; presets/prnd.yaml offers R, N, D)")
    return Scenario(name=path.stem, path=path, description=str(doc.get("description", "")),
                    duration_s=float(dur), events=sorted(events, key=lambda e: e.t_s),
                    plant=doc.get("plant") or {}, controller=doc.get("controller") or {}, params=files)
