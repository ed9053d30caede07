"""Gear, state and fault codes of the public contract, for code that must not import ROS.

They mirror the constants of ``parkact_msgs`` (GearRequest, ActuatorStatus); a test keeps
the two in step.
"""
import enum


class Gear(enum.IntEnum):
    P = 0
    NOT_P = 1
    R = 2
    N = 3
    D = 4
    UNKNOWN = 255


#: gears this actuator can be asked for today (R, N, D are reserved, thesis ch. 8)
SUPPORTED_GEARS = (Gear.P, Gear.NOT_P)

GEAR_NAMES = {"P": Gear.P, "notP": Gear.NOT_P, "NOT_P": Gear.NOT_P, "not-P": Gear.NOT_P,
              "R": Gear.R, "N": Gear.N, "D": Gear.D}


class State(enum.IntEnum):
    BOOT = 0
    SPRING_LOADING = 1
    READY = 2
    SHIFTING = 3
    FAULT = 4
    EMERGENCY = 5


class FaultBit(enum.IntFlag):
    NONE = 0
    OVERCURRENT = 1
    STALL = 2
    POSITION_SENSOR = 4
    CURRENT_SENSOR = 8
    MEASUREMENT_TIMEOUT = 16
    SHIFT_TIMEOUT = 32
    POWER_LOSS = 64
    OVERTEMPERATURE = 128
    SPRING_LOAD_TIMEOUT = 256
    DRIVE_CIRCUIT = 512          # no armature current under a full command, the supply present
    UNDERVOLTAGE = 1024          # the bridge shut off by a low supply while a move out of P ran: latch released


def fault_names(bits: int) -> str:
    names = [f.name for f in FaultBit if f and bits & f]
    return "|".join(names) if names else "none"


def check_requested_gear(code, supported=SUPPORTED_GEARS) -> tuple[Gear | None, str]:
    """The gear a request asks for, or None with the reason it cannot be asked for;
    ``supported``: the gears this actuator's configuration offers (``gears`` in the controller's
    and the selector's files: P/not-P by default, P/R/N/D with ``presets/prnd.yaml``)."""
    names = ", ".join(g.name for g in supported)
    try:
        gear = Gear(int(code))
    except (ValueError, TypeError, OverflowError):
        return None, f"refused: unknown gear code {code!r} ({', '.join(f'{g.name}={int(g)}' for g in supported)})"
    if gear not in supported:
        return None, f"refused: gear {gear.name} is not one this actuator offers ({names})"
    return gear, ""


def parse_gear_list(values) -> tuple[Gear, ...]:
    """``gears: [P, notP]`` or ``[P, R, N, D]``: names to gears, P among them, not-P and R/N/D
    not mixed (not-P is "any gear but P" of a two-position gearbox). ValueError otherwise."""
    if not isinstance(values, (list, tuple)) or not values:
        raise ValueError("must be a list of gear names")
    gears = tuple(parse_gear(v) for v in values)
    if Gear.P not in gears or Gear.UNKNOWN in gears or len(set(gears)) != len(gears):
        raise ValueError("must name P, each gear once")
    if Gear.NOT_P in gears and len(gears) > 2:
        raise ValueError("notP is the other gear of a two-position gearbox: not with R, N, D")
    return tuple(sorted(gears))


def parse_gear(value) -> Gear:
    """A gear from a code (0, 1, ...) or a name ("P", "notP"); ValueError otherwise."""
    if isinstance(value, str):
        if value in GEAR_NAMES:
            return GEAR_NAMES[value]
        try:
            value = int(value)
        except ValueError:
            raise ValueError(f"unknown gear {value!r}; use P, notP, R, N or D") from None
    try:
        return Gear(int(value))
    except (ValueError, TypeError, OverflowError):
        raise ValueError(f"unknown gear code {value!r}; known: "
                         + ", ".join(f"{g.value}={g.name}" for g in Gear)) from None
