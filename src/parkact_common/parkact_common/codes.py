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

GEAR_NAMES = {"P": Gear.P, "notP": Gear.NOT_P, "NOT_P": Gear.NOT_P, "not-P": Gear.NOT_P}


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


def fault_names(bits: int) -> str:
    names = [f.name for f in FaultBit if f and bits & f]
    return "|".join(names) if names else "none"


def check_requested_gear(code) -> tuple[Gear | None, str]:
    """The gear a request asks for, or None with the reason it cannot be asked for."""
    try:
        gear = Gear(int(code))
    except (ValueError, TypeError, OverflowError):
        return None, f"refused: unknown gear code {code!r} (P=0, NOT_P=1)"
    if gear not in SUPPORTED_GEARS:
        return None, f"refused: gear {gear.name} is reserved, not supported by this actuator (P, NOT_P)"
    return gear, ""


def parse_gear(value) -> Gear:
    """A gear from a code (0, 1, ...) or a name ("P", "notP"); ValueError otherwise."""
    if isinstance(value, str):
        if value in GEAR_NAMES:
            return GEAR_NAMES[value]
        try:
            value = int(value)
        except ValueError:
            raise ValueError(f"unknown gear {value!r}; use P or notP") from None
    try:
        return Gear(int(value))
    except (ValueError, TypeError, OverflowError):
        raise ValueError(f"unknown gear code {value!r}; known: "
                         + ", ".join(f"{g.value}={g.name}" for g in Gear)) from None
