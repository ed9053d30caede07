"""The vehicle interlocks of a shift-by-wire selector, without ROS.

The rules real systems apply, each a parameter in ``config/selector.yaml`` ``interlocks``:

- leave P only with the brake pressed;
- P only below ``p_max_speed_kph`` (above it refused, or held until the speed drops when
  ``p_defer`` is set, for at most ``p_defer_timeout_s``);
- R refused above ``r_max_speed_kph`` forward, D above it backward;
- auto-P when the ignition goes off (``auto_p_on_ignition_off``);
- with the ignition validly off, nothing but P (``only_p_with_ignition_off``).

A signal that is missing (never received, or older than ``vehicle_timeout_s``) or flagged
invalid by its sender is **never taken as permission**: a rule that needs it refuses. With
``require_vehicle`` false (a bench without a vehicle: the default simulated stack) the rules
apply only once vehicle signals have been received at all.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from parkact_common.codes import Gear
from parkact_common.params_io import Reader


@dataclass(frozen=True)
class InterlockParams:
    require_vehicle: bool
    brake_to_leave_p: bool
    p_max_speed_kph: float
    p_defer: bool
    p_defer_timeout_s: float
    r_max_speed_kph: float
    auto_p_on_ignition_off: bool
    only_p_with_ignition_off: bool
    vehicle_timeout_s: float


def parse_interlocks(r: Reader) -> InterlockParams:
    return InterlockParams(
        require_vehicle=r.boolean("require_vehicle"), brake_to_leave_p=r.boolean("brake_to_leave_p"),
        p_max_speed_kph=r.number("p_max_speed_kph", 0.0, 50.0), p_defer=r.boolean("p_defer"),
        p_defer_timeout_s=r.number("p_defer_timeout_s", 0.0, 600.0),
        r_max_speed_kph=r.number("r_max_speed_kph", 0.0, 50.0),
        auto_p_on_ignition_off=r.boolean("auto_p_on_ignition_off"),
        only_p_with_ignition_off=r.boolean("only_p_with_ignition_off"),
        vehicle_timeout_s=r.number("vehicle_timeout_s", 0.005, 10.0))


@dataclass(frozen=True)
class Vehicle:
    """The last vehicle signals and when they came (s, the selector's clock). A signal whose
    ``*_valid`` is false is unknown, whatever its value."""

    speed_kph: float            # + forward, - backward
    brake_pressed: bool
    ignition_on: bool
    speed_valid: bool
    brake_valid: bool
    ignition_valid: bool
    received_s: float


def fresh(v: Vehicle | None, now_s: float, p: InterlockParams) -> Vehicle | None:
    """``v`` if it came within ``p.vehicle_timeout_s`` of ``now_s``, else None (unknown)."""
    return v if v is not None and now_s - v.received_s <= p.vehicle_timeout_s else None


def speed_known(v: Vehicle | None, now_s: float, p: InterlockParams) -> float | None:
    v = fresh(v, now_s, p)
    return v.speed_kph if v is not None and v.speed_valid and math.isfinite(v.speed_kph) else None


ACCEPT, REFUSE, DEFER = "accept", "refuse", "defer"


def check(gear: Gear, current: Gear, vehicle: Vehicle | None, ever_heard: bool, now_s: float,
          p: InterlockParams) -> tuple[str, str]:
    """(``accept`` | ``refuse`` | ``defer``, the reason) for a request for ``gear`` while the
    actuator reports ``current``."""
    if not p.require_vehicle and not ever_heard:
        return ACCEPT, "no vehicle signals on this bench (interlocks.require_vehicle false)"
    v = fresh(vehicle, now_s, p)
    age = "never received" if vehicle is None else f"{now_s - vehicle.received_s:.2f} s old"
    if gear == Gear.P:
        speed = speed_known(vehicle, now_s, p)
        if speed is None:
            why = "missing (" + age + ")" if v is None else "flagged invalid"
            return (DEFER if p.p_defer else REFUSE), f"P needs the vehicle speed below {p.p_max_speed_kph:g} km/h: speed {why}"
        if abs(speed) > p.p_max_speed_kph:
            verdict = DEFER if p.p_defer else REFUSE
            return verdict, (f"P {'held' if p.p_defer else 'refused'}: {abs(speed):.1f} km/h is above "
                             f"{p.p_max_speed_kph:g} km/h")
    if gear != Gear.P and p.only_p_with_ignition_off and v is not None and v.ignition_valid and not v.ignition_on:
        # a lever still held in R or D as the ignition goes off asks again (the CAN bridge repeats
        # a held lever): taken while the auto-P was still on its way, it drove the car out of P
        return REFUSE, f"{gear.name} refused: the ignition is off (only P)"
    if current == Gear.P and gear != Gear.P and p.brake_to_leave_p:
        if v is None or not v.brake_valid:
            return REFUSE, f"leaving P needs the brake pressed: brake signal {'missing (' + age + ')' if v is None else 'flagged invalid'}"
        if not v.brake_pressed:
            return REFUSE, "leaving P needs the brake pressed"
    if gear in (Gear.R, Gear.D):
        speed = speed_known(vehicle, now_s, p)
        if speed is None:
            return REFUSE, f"{gear.name} needs the vehicle speed: missing or invalid"
        wrong_way = speed if gear == Gear.R else -speed
        if wrong_way > p.r_max_speed_kph:
            return REFUSE, (f"{gear.name} refused: moving {'forward' if gear == Gear.R else 'backward'} at "
                            f"{abs(speed):.1f} km/h, above {p.r_max_speed_kph:g} km/h")
    return ACCEPT, "interlocks met"


def ignition_went_off(before: Vehicle | None, after: Vehicle) -> bool:
    """A valid ignition-on followed by a valid ignition-off (an invalid one is no event)."""
    return (before is not None and before.ignition_valid and before.ignition_on
            and after.ignition_valid and not after.ignition_on)
