"""The CAN frames of ``config/can/parkact.dbc``, E2E protected, without ROS.

Decoding and encoding are cantools' (the DBC is the one description of the frames). The
protection is AUTOSAR E2E profile 1's idea: a 4-bit alive counter and a CRC-8 (SAE J1850, the
``crc`` package's catalogue entry) over the frame's data id (two bytes, little-endian; the
DBC's ``E2EDataId``) and its payload without the CRC byte. A receiver checks, in order: the
frame's length, the CRC, the counter (one more than the last accepted; a repeat or a jump is
refused, and a jump resynchronises on the next frame), and the age of the last good frame
(older than ``stale_cycles`` of its ``GenMsgCycleTime``: stale).
"""
from __future__ import annotations

import contextlib
import os
import socket
from dataclasses import dataclass, field
from pathlib import Path

import cantools
from crc import Calculator, Crc8

from parkact_common.config import config_path

# (table driven: bit by bit it took 265 us a frame here, a bridge on a busy machine then fell seconds
# behind its bus; the table takes 30 us)
_CRC8 = Calculator(Crc8.SAEJ1850, optimized=True)


def open_bus(interface: str, channel: str, port: int, receive_buffer_bytes: int = 0):
    """A python-can bus (``port`` for ``udp_multicast`` only); frames sent are not received back.

    ``receive_buffer_bytes`` > 0: the bus socket's receive buffer (``SO_RCVBUF``, which the kernel
    caps at ``net.core.rmem_max``), for a bus with a socket (socketcan, udp_multicast). The
    default 208 KiB holds ~270 small datagrams: a 300-frame babble at 1 kHz, met while the bridge's
    reader was descheduled beside a real-time stack, arrived as 178 frames."""
    import can
    kwargs = {"port": port} if interface == "udp_multicast" else {}
    bus = can.Bus(interface=interface, channel=channel, receive_own_messages=False, **kwargs)
    if receive_buffer_bytes > 0:
        with _bus_socket(bus) as sock:
            if sock is not None:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, int(receive_buffer_bytes))
    return bus


def receive_buffer_bytes(bus) -> int | None:
    """The bus socket's receive buffer as the kernel reports it (bytes: its default, or twice a
    size set, the half it keeps for its own bookkeeping included), or None for a bus without a
    socket."""
    with _bus_socket(bus) as sock:
        return None if sock is None else int(sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF))


@contextlib.contextmanager
def _bus_socket(bus):
    """A second handle on the bus's own socket, or None for a bus without one (python-can has
    no option for the socket's buffers; an option set through the duplicate is the socket's,
    and closing the duplicate leaves the bus's open)."""
    try:
        fd = bus.fileno()
    except (NotImplementedError, AttributeError):
        fd = None
    if fd is None or fd < 0:
        yield None
        return
    dup = socket.socket(fileno=os.dup(fd))
    try:
        yield dup
    finally:
        dup.close()


def load_dbc(path: str | Path | None = None):
    return cantools.database.load_file(str(path or config_path("can/parkact.dbc")))


def _data_id(msg) -> int:
    return int(msg.dbc.attributes["E2EDataId"].value)


def _crc_byte(msg) -> int:
    sig = msg.get_signal_by_name("CRC")
    return sig.start // 8


def e2e_crc(msg, payload: bytes) -> int:
    """CRC-8 SAE J1850 over the data id (LE) and ``payload`` without its CRC byte."""
    k = _crc_byte(msg)
    did = _data_id(msg)
    return _CRC8.checksum(bytes([did & 0xFF, did >> 8]) + payload[:k] + payload[k + 1:])


@dataclass
class Sender:
    """Encodes one message name's frames with a running alive counter and their CRC."""

    db: object
    name: str
    counter: int = 0

    def encode(self, signals: dict) -> bytes:
        msg = self.db.get_message_by_name(self.name)
        self.counter = (self.counter + 1) % 16
        data = bytearray(msg.encode({**signals, "AliveCounter": self.counter, "CRC": 0}, scaling=True))
        data[_crc_byte(msg)] = e2e_crc(msg, bytes(data))
        return bytes(data)

    @property
    def frame_id(self) -> int:
        return self.db.get_message_by_name(self.name).frame_id


def received_monotonic_s(frame_timestamp_s: float, now_monotonic_s: float, now_wall_s: float) -> float:
    """When a frame was received, on the monotonic clock.

    python-can stamps a received frame on the wall clock (``time.time()`` base; the kernel's
    ``SO_TIMESTAMPNS`` receive time for ``udp_multicast`` and ``socketcan``), so its age is
    ``now_wall_s - frame_timestamp_s``. A frame without a stamp (0) or stamped after now (the
    wall clock stepped back) counts as received now.
    """
    if frame_timestamp_s <= 0.0:
        return now_monotonic_s
    return now_monotonic_s - max(0.0, now_wall_s - frame_timestamp_s)


@dataclass
class Verdict:
    ok: bool
    name: str | None
    reason: str = ""
    signals: dict = field(default_factory=dict)


class Receiver:
    """Checks and decodes frames; counts what it refused, by reason."""

    def __init__(self, db, names, stale_cycles: int = 3):
        self.db = db
        self.stale_cycles = stale_cycles
        self.msgs = {db.get_message_by_name(n).frame_id: db.get_message_by_name(n) for n in names}
        self.last_counter: dict[str, int | None] = {m.name: None for m in self.msgs.values()}
        self.last_ok_s: dict[str, float | None] = {m.name: None for m in self.msgs.values()}
        self.rejected: dict[str, int] = {}
        self.accepted = 0

    def _reject(self, name, reason) -> Verdict:
        key = reason.split(" (")[0]
        self.rejected[key] = self.rejected.get(key, 0) + 1
        return Verdict(False, name, reason)

    def check(self, frame_id: int, data: bytes, received_s: float, now_s: float | None = None) -> Verdict:
        """Check one frame received at ``received_s``, taken at ``now_s`` (the same by default).

        A good frame that waited in the receive buffer longer than its message's stale time
        (``stale_cycles`` cycles) is refused as late: a reader descheduled for seconds then took
        its whole backlog as new and published a speed seconds old as the vehicle's. Its alive
        counter still counts, so the fresh frames after it are in sequence.
        """
        msg = self.msgs.get(frame_id)
        if msg is None:
            return Verdict(False, None, "not ours")         # other traffic: neither counted nor an error
        if len(data) != msg.length:
            return self._reject(msg.name, f"wrong length ({len(data)} bytes, the DBC says {msg.length})")
        if data[_crc_byte(msg)] != e2e_crc(msg, bytes(data)):
            return self._reject(msg.name, "CRC mismatch")
        signals = msg.decode(bytes(data), scaling=True, decode_choices=False)
        counter = int(signals["AliveCounter"])
        last = self.last_counter[msg.name]
        if last is not None:
            delta = (counter - last) % 16
            if delta == 0:
                return self._reject(msg.name, "counter repeated")
            if delta != 1:
                self.last_counter[msg.name] = counter       # resynchronise on the next frame
                return self._reject(msg.name, f"counter jumped (by {delta})")
        self.last_counter[msg.name] = counter
        waited_s = (received_s if now_s is None else now_s) - received_s
        if waited_s > self._stale_after_s(msg):
            return self._reject(msg.name, f"late (waited {waited_s * 1e3:.0f} ms in the receive buffer)")
        self.last_ok_s[msg.name] = received_s
        self.accepted += 1
        return Verdict(True, msg.name, "", signals)

    def stale(self, name: str, now_s: float) -> bool:
        """No good frame of ``name`` for ``stale_cycles`` of its cycle time (or none at all)."""
        last = self.last_ok_s[name]
        return last is None or now_s - last > self._stale_after_s(self.db.get_message_by_name(name))

    def _stale_after_s(self, msg) -> float:
        return self.stale_cycles * msg.cycle_time * 1e-3
