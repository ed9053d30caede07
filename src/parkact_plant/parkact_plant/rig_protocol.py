"""The rig protocol, host side: frames and messages between the ``rig`` node and the rig's MCU
(``docs/rig-protocol.md``, protocol version :data:`PROTOCOL_VERSION`). Plain Python, no ROS.

A frame is ``COBS(payload + CRC16) + b"\\x00"``: the payload is a type byte and a fixed
little-endian layout, the CRC is CRC-16/CCITT-FALSE over the payload, little-endian. COBS
(the ``cobs`` package) leaves the zero byte free as the delimiter, so a receiver that lost
bytes resynchronises at the next zero. The MCU's side is the C library in ``firmware/``;
``firmware/test/vectors.txt`` holds frames both sides must produce and read byte for byte.
"""
from __future__ import annotations

import binascii
import struct
from dataclasses import astuple, dataclass

from cobs import cobs

PROTOCOL_VERSION = 2          # 2: COMMAND.enable bit 1 releases the latch

HELLO, CONFIG, COMMAND, RESET_FAULT = 0x01, 0x02, 0x03, 0x04
HELLO_ACK, CONFIG_ACK, SAMPLE, FAULT = 0x81, 0x82, 0x83, 0x84

BRIDGE_OPEN, BRIDGE_DRIVE, BRIDGE_BRAKE = 0, 1, 2
BRIDGE_NAMES = {BRIDGE_OPEN: "open", BRIDGE_DRIVE: "drive", BRIDGE_BRAKE: "brake"}

#: the MCU's latched fault flags (SAMPLE.faults), cleared by RESET_FAULT
MCU_FAULTS = {1 << 0: "watchdog", 1 << 1: "bad_frame", 1 << 2: "duty_clamped", 1 << 3: "unconfigured_command",
              1 << 4: "version_mismatch", 1 << 5: "bad_config"}
FLAG_WATCHDOG_TRIPPED = 1 << 0
FLAG_LATCH_RELEASED = 1 << 1
#: COMMAND.enable bits
CMD_ENABLE = 1 << 0
CMD_RELEASE_LATCH = 1 << 1
FAULT_CODES = {1: "version mismatch", 2: "bad config", 3: "watchdog"}

#: duty as a signed Q15 fraction of the supply
Q15 = 32767
MAX_PAYLOAD = 32


class FrameError(ValueError):
    """Bytes that are no valid frame (COBS, CRC, length or type)."""


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF; check value 0x29B1): the standard
    library's ``binascii.crc_hqx`` with that initial value."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode_frame(payload: bytes) -> bytes:
    if len(payload) > MAX_PAYLOAD:
        raise FrameError(f"payload of {len(payload)} bytes, at most {MAX_PAYLOAD}")
    return cobs.encode(payload + struct.pack("<H", crc16(payload))) + b"\x00"


def decode_frame(body: bytes) -> bytes:
    """The bytes between two delimiters -> the payload (FrameError if invalid)."""
    try:
        raw = cobs.decode(body)
    except cobs.DecodeError as exc:
        raise FrameError(f"COBS: {exc}") from None
    if len(raw) < 3:
        raise FrameError(f"frame of {len(raw)} bytes is too short")
    payload, (crc,) = raw[:-2], struct.unpack("<H", raw[-2:])
    if crc != crc16(payload):
        raise FrameError(f"CRC 0x{crc:04x}, computed 0x{crc16(payload):04x}")
    return payload


@dataclass(frozen=True)
class Hello:
    version: int = PROTOCOL_VERSION
    TYPE = HELLO
    FMT = struct.Struct("<BH")


@dataclass(frozen=True)
class HelloAck:
    version: int
    board_id: int
    adc_bits: int
    firmware_build: int
    TYPE = HELLO_ACK
    FMT = struct.Struct("<BHIBI")


@dataclass(frozen=True)
class Config:
    control_period_us: int
    watchdog_ms: int
    brake_ms: int
    pwm_frequency_hz: int
    duty_limit_q15: int
    TYPE = CONFIG
    FMT = struct.Struct("<BIHHIH")


@dataclass(frozen=True)
class ConfigAck(Config):
    TYPE = CONFIG_ACK


@dataclass(frozen=True)
class Command:
    seq: int
    enable: int
    duty_q15: int
    answers_sample_seq: int
    TYPE = COMMAND
    FMT = struct.Struct("<BHBhH")


@dataclass(frozen=True)
class ResetFault:
    TYPE = RESET_FAULT
    FMT = struct.Struct("<B")


@dataclass(frozen=True)
class Sample:
    seq: int
    mcu_time_us: int
    pot_counts: int
    current_counts: int
    supply_counts: int
    bridge_state: int
    flags: int
    faults: int
    last_command_seq: int
    duty_q15: int
    TYPE = SAMPLE
    FMT = struct.Struct("<BHIHHHBBHHh")

    @property
    def watchdog_tripped(self) -> bool:
        return bool(self.flags & FLAG_WATCHDOG_TRIPPED)

    @property
    def latch_released(self) -> bool:
        return bool(self.flags & FLAG_LATCH_RELEASED)


@dataclass(frozen=True)
class Fault:
    faults: int
    code: int
    TYPE = FAULT
    FMT = struct.Struct("<BHB")


MESSAGES = {cls.TYPE: cls for cls in (Hello, HelloAck, Config, ConfigAck, Command, ResetFault, Sample, Fault)}
#: bytes on the wire per frame of each type (payload + CRC + COBS overhead + delimiter)
FRAME_BYTES = {t: cls.FMT.size + 2 + 1 + 1 for t, cls in MESSAGES.items()}


def pack(msg) -> bytes:
    """A message -> its payload."""
    return msg.FMT.pack(msg.TYPE, *astuple(msg))


def unpack(payload: bytes):
    """A payload -> its message (FrameError for an unknown type or a wrong length)."""
    cls = MESSAGES.get(payload[0]) if payload else None
    if cls is None:
        raise FrameError(f"unknown message type 0x{payload[0]:02x}" if payload else "empty payload")
    if len(payload) != cls.FMT.size:
        raise FrameError(f"{cls.__name__}: {len(payload)} bytes, expected {cls.FMT.size}")
    return cls(*cls.FMT.unpack(payload)[1:])


def encode(msg) -> bytes:
    """A message -> its frame, delimiter included."""
    return encode_frame(pack(msg))


class FrameReader:
    """Bytes in as they arrive, messages out: splits on the delimiter, counts what it rejects.

    A burst of garbage costs at most the frames it overlaps: bytes past ``max_frame`` without
    a delimiter are dropped, and the next zero starts afresh.
    """

    def __init__(self, max_frame: int = 2 * (MAX_PAYLOAD + 4)):
        self.max_frame = max_frame
        self._buf = bytearray()
        self._overflow = False
        self._skip = False
        self.frames = 0
        self.bad_frames = 0
        self.last_error = ""

    def resync(self) -> None:
        """Input was discarded: what follows starts mid-frame, so the bytes up to the next
        delimiter are skipped, not counted as a bad frame."""
        self._buf.clear()
        self._overflow = False
        self._skip = True

    def feed(self, data: bytes) -> list:
        out = []
        start = 0
        if self._skip:
            end = data.find(b"\x00")
            if end < 0:
                return out
            self._skip = False
            start = end + 1
        while True:
            end = data.find(b"\x00", start)
            if end < 0:
                self._append(data[start:])
                return out
            self._append(data[start:end])
            body, overflow = bytes(self._buf), self._overflow
            self._buf.clear()
            self._overflow = False
            start = end + 1
            if not body and not overflow:
                continue
            try:
                if overflow:
                    raise FrameError(f"more than {self.max_frame} bytes without a delimiter")
                out.append(unpack(decode_frame(body)))
                self.frames += 1
            except FrameError as exc:
                self.bad_frames += 1
                self.last_error = str(exc)

    def _append(self, chunk: bytes) -> None:
        if self._overflow:
            return
        if len(self._buf) + len(chunk) > self.max_frame:
            self._overflow = True
            self._buf.clear()
            return
        self._buf += chunk


def vector_messages() -> list[tuple[str, object]]:
    """The shared test vectors (``firmware/test/vectors.txt``): one of each message, values
    chosen to exercise signs, zeros inside the payload (COBS) and every byte of the wider fields."""
    return [
        ("hello", Hello(PROTOCOL_VERSION)),
        ("hello_other", Hello(PROTOCOL_VERSION + 1)),
        ("hello_ack", HelloAck(PROTOCOL_VERSION, 0x5041524B, 12, 20261216)),
        ("config", Config(1000, 20, 100, 10000, 32112)),
        ("config_ack", ConfigAck(1000, 20, 100, 10000, 32112)),
        ("command", Command(513, 1, -16384, 0xFFFE)),
        ("command_off", Command(0, 0, 0, 0)),
        ("command_release", Command(7, CMD_RELEASE_LATCH, 0, 6)),
        ("reset_fault", ResetFault()),
        ("sample", Sample(65535, 0x01020304, 4095, 2048, 2457, BRIDGE_DRIVE, 0, 0x0004, 7, 32767)),
        ("sample_watchdog", Sample(0, 4000000000, 0, 0, 0, BRIDGE_BRAKE, FLAG_WATCHDOG_TRIPPED, 0x0001, 65535, -32767)),
        ("fault", Fault(0x0010, 1)),
    ]


def write_vectors(path) -> None:
    """``name payload-hex frame-hex`` per line, as the C tests read them."""
    with open(path, "w") as f:
        f.write("# rig protocol v%d test vectors: name, payload (hex), frame with delimiter (hex).\n"
                "# Written by parkact_plant.rig_protocol.write_vectors; checked by tests/test_rig_protocol.py\n"
                "# and firmware/test/test_fw.c.\n" % PROTOCOL_VERSION)
        for name, msg in vector_messages():
            f.write(f"{name} {pack(msg).hex()} {encode(msg).hex()}\n")
