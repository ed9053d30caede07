"""The control loop's ROS messages in their serialized (CDR) form, written and read with ``struct``.

In lockstep the plant and the controller do little else per period than move three small
messages, and rclpy's conversion between Python message objects and C structs is a large part
of that: building and publishing a ``Current`` (no reader) costs ~11 us, packing it here and
publishing the bytes ~3 us; a take into an object ~12-15 us, a raw take and an unpack ~3 us.

The layout is plain CDR (XCDR1) as ``rmw_fastrtps`` writes it: a 4-byte encapsulation header
(``00 01 00 00``: little-endian), then the fields, each aligned to its own size counted from the
end of that header; strings are a uint32 length (with the terminating NUL), the bytes, a NUL;
sequences a uint32 count and the elements. Messages in another encapsulation (big-endian, from
some other machine) are decoded by rclpy instead. ``tests/test_cdr.py`` checks every function
against ``rclpy.serialization`` on random values.
"""
from __future__ import annotations

import struct

_ENCAP_LE = b"\x00\x01\x00\x00"
_HEADER = struct.Struct("<iII")          # stamp.sec, stamp.nanosec, len(frame_id) + 1


def _header(sec: int, nanosec: int, frame_id: bytes) -> bytes:
    """Encapsulation + std_msgs/Header, padded to the next 4-byte boundary of the payload."""
    head = _HEADER.pack(sec, nanosec, len(frame_id) + 1) + frame_id + b"\x00"
    return _ENCAP_LE + head + b"\x00" * (-len(head) % 4)


def _pad8(buf: bytes) -> bytes:
    return buf + b"\x00" * (-(len(buf) - 4) % 8)


def encode_motor_command(sec: int, nanosec: int, voltage_v: float, enable: bool, release_latch: bool = False,
                         frame_id: bytes = b"") -> bytes:
    """``parkact_msgs/msg/MotorCommand``: header, float64 voltage, bool enable, bool release_latch."""
    return _pad8(_header(sec, nanosec, frame_id)) + struct.pack("<d??", voltage_v, enable, release_latch)


def encode_current(sec: int, nanosec: int, current_a: float, watchdog_tripped: bool = False,
                   frame_id: bytes = b"") -> bytes:
    """``parkact_msgs/msg/Current``: header, float64 current, bool watchdog_tripped."""
    return _pad8(_header(sec, nanosec, frame_id)) + struct.pack("<d?", current_a, watchdog_tripped)


def encode_supply_voltage(sec: int, nanosec: int, voltage_v: float, frame_id: bytes = b"") -> bytes:
    """``parkact_msgs/msg/SupplyVoltage``: header, float64 voltage."""
    return _pad8(_header(sec, nanosec, frame_id)) + struct.pack("<d", voltage_v)


def encode_joint_position(sec: int, nanosec: int, name: bytes, position: float, frame_id: bytes = b"") -> bytes:
    """``sensor_msgs/msg/JointState`` of one joint with a position only (no velocity, effort)."""
    buf = _header(sec, nanosec, frame_id) + struct.pack("<II", 1, len(name) + 1) + name + b"\x00"
    buf += b"\x00" * (-(len(buf) - 4) % 4) + struct.pack("<I", 1)
    return _pad8(buf) + struct.pack("<dII", position, 0, 0)


def encode_clock(sec: int, nanosec: int) -> bytes:
    """``rosgraph_msgs/msg/Clock``: builtin_interfaces/Time."""
    return _ENCAP_LE + struct.pack("<iI", sec, nanosec)


def _pad4(buf: bytes) -> bytes:
    return buf + b"\x00" * (-(len(buf) - 4) % 4)


def encode_joint_states(sec: int, nanosec: int, names: tuple[bytes, ...], position: tuple[float, ...],
                        velocity: tuple[float, ...], frame_id: bytes = b"") -> bytes:
    """``sensor_msgs/msg/JointState`` with names, positions and velocities (no effort)."""
    buf = _header(sec, nanosec, frame_id) + struct.pack("<I", len(names))
    for name in names:
        buf = _pad4(buf) + struct.pack("<I", len(name) + 1) + name + b"\x00"
    for values in (position, velocity):
        buf = _pad4(buf) + struct.pack("<I", len(values))
        if values:
            buf = _pad8(buf) + struct.pack(f"<{len(values)}d", *values)
    return _pad4(buf) + struct.pack("<I", 0)


# after the header, padded to 8: eight float64, three bools, float64, uint32, float64
_PLANT_STATE = struct.Struct("<8d3?5xdI4xd")


def encode_plant_state(sec: int, nanosec: int, cable_position: float, drive_runner_position: float,
                       motor_speed: float, motor_current: float, motor_voltage: float, supply_voltage: float,
                       spring_force: float, gearbox_force: float, latched: bool, magnet_powered: bool,
                       bridge_enabled: bool, cable_speed: float, faults: int, command_age: float,
                       frame_id: bytes = b"") -> bytes:
    """``parkact_msgs/msg/PlantState``, its fields in the message's order."""
    return _pad8(_header(sec, nanosec, frame_id)) + _PLANT_STATE.pack(
        cable_position, drive_runner_position, motor_speed, motor_current, motor_voltage, supply_voltage,
        spring_force, gearbox_force, latched, magnet_powered, bridge_enabled, cable_speed, faults, command_age)


def _append_aligned(buf: bytearray, fmt: str, values) -> None:
    """CDR: each primitive aligned to its own size, counted from the end of the encapsulation."""
    for code, value in zip(fmt, values):
        size = struct.calcsize("<" + code)
        buf += b"\x00" * (-(len(buf) - 4) % size)
        buf += struct.pack("<" + code, value)


#: RigState after its header: bool, u16, u32, u16 x3, u8, bool, u16 x2, f64 x3, u32 x5, bool
_RIG_STATE_FIELDS = "?HIHHHB?HHdddIIIII?"


def encode_rig_state(sec: int, nanosec: int, link_up: bool, sample_seq: int, mcu_time_us: int, pot_counts: int,
                     current_counts: int, supply_counts: int, bridge_state: int, watchdog_tripped: bool,
                     mcu_faults: int, last_command_seq: int, duty: float, round_trip: float,
                     round_trip_receipt: float, frames: int,
                     crc_errors: int, lost_frames: int, mcu_resets: int, watchdog_trips: int,
                     latch_released: bool = False, frame_id: bytes = b"") -> bytes:
    """``parkact_msgs/msg/RigState``, its fields in the message's order."""
    # (the header unpadded: the first field is a bool, aligned to 1)
    buf = bytearray(_ENCAP_LE + _HEADER.pack(sec, nanosec, len(frame_id) + 1) + frame_id + b"\x00")
    _append_aligned(buf, _RIG_STATE_FIELDS, (link_up, sample_seq, mcu_time_us, pot_counts, current_counts,
                                             supply_counts, bridge_state, watchdog_tripped, mcu_faults,
                                             last_command_seq, duty, round_trip, round_trip_receipt, frames,
                                             crc_errors, lost_frames,
                                             mcu_resets, watchdog_trips, latch_released))
    return bytes(buf)


class _Reader:
    """Little-endian CDR read from ``data`` (the encapsulation header already checked)."""

    __slots__ = ("data", "pos")

    def __init__(self, data: bytes):
        self.data = data
        self.pos = 4

    def take(self, fmt: str, size: int, align: int):
        self.pos += -(self.pos - 4) % align
        value = struct.unpack_from(fmt, self.data, self.pos)
        self.pos += size
        return value

    def remaining(self) -> int:
        return len(self.data) - self.pos

    def string(self) -> None:
        (n,) = self.take("<I", 4, 4)
        self.pos += n

    def header_s(self) -> float:
        sec, nanosec = self.take("<iI", 8, 4)
        self.string()                                   # frame_id
        return sec + nanosec * 1e-9


def header_stamp_s(data: bytes) -> float:
    """The ``header.stamp`` of a serialized message whose first field is a std_msgs/Header, s
    (any such type: lets an observer take messages raw and decode them later)."""
    sec, nanosec = struct.unpack_from("<iI" if data[1] & 1 else ">iI", data, 4)
    return sec + nanosec * 1e-9


def _little_endian(data: bytes) -> bool:
    return len(data) >= 4 and data[0] == 0 and data[1] == 1


def _fallback(data: bytes, type_name: str):
    """``(message, stamp_s)`` decoded by rclpy."""
    from rclpy.serialization import deserialize_message

    from .qos import stamp_to_s
    if type_name == "MotorCommand":
        from parkact_msgs.msg import MotorCommand as cls
    elif type_name == "Current":
        from parkact_msgs.msg import Current as cls
    elif type_name == "SupplyVoltage":
        from parkact_msgs.msg import SupplyVoltage as cls
    else:
        from sensor_msgs.msg import JointState as cls
    m = deserialize_message(data, cls)
    return m, stamp_to_s(m.header.stamp)


def decode_motor_command(data: bytes) -> tuple[float, float, bool, bool]:
    """``(stamp_s, voltage_v, enable, release_latch)`` of a serialized MotorCommand."""
    if not _little_endian(data):
        m, t = _fallback(data, "MotorCommand")
        return t, m.voltage, m.enable, m.release_latch
    r = _Reader(data)
    t = r.header_s()
    (v,) = r.take("<d", 8, 8)
    (en,) = r.take("<?", 1, 1)
    (release,) = r.take("<?", 1, 1)
    return t, v, en, release


def decode_current(data: bytes) -> tuple[float, float, bool]:
    """``(stamp_s, current_a, watchdog_tripped)`` of a serialized Current (a sample of the
    earlier layout, without the flag, as a bag recorded before it holds: False)."""
    if not _little_endian(data):
        m, t = _fallback(data, "Current")
        return t, m.current, m.watchdog_tripped
    r = _Reader(data)
    t = r.header_s()
    (i,) = r.take("<d", 8, 8)
    if r.remaining() < 1:
        return t, i, False
    (held,) = r.take("<?", 1, 1)
    return t, i, held


def decode_supply_voltage(data: bytes) -> tuple[float, float]:
    """``(stamp_s, voltage_v)`` of a serialized SupplyVoltage."""
    if not _little_endian(data):
        m, t = _fallback(data, "SupplyVoltage")
        return t, m.voltage
    r = _Reader(data)
    t = r.header_s()
    (v,) = r.take("<d", 8, 8)
    return t, v


def decode_joint_position(data: bytes) -> tuple[float, float | None]:
    """``(stamp_s, position[0])`` of a serialized JointState; None when it has no position."""
    if not _little_endian(data):
        m, t = _fallback(data, "JointState")
        return t, (m.position[0] if len(m.position) else None)
    r = _Reader(data)
    t = r.header_s()
    (n_names,) = r.take("<I", 4, 4)
    for _ in range(n_names):
        r.string()
    (n_pos,) = r.take("<I", 4, 4)
    if n_pos == 0:
        return t, None
    (x,) = r.take("<d", 8, 8)
    return t, x
