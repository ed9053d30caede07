"""The host's end of the rig's serial link, without ROS: open the port, shake hands, send
commands, read samples, keep the link's health figures; and the calibration that turns the
MCU's raw counts into SI. The ``rig`` node (:mod:`parkact_plant.rig_node`) binds it to topics.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

from . import rig_protocol as proto


class RigError(RuntimeError):
    """The rig cannot be used as asked: the port, the handshake, the version (says which)."""


@dataclass(frozen=True)
class RigCalibration:
    """Raw counts -> SI. Pot: two-point line through ``(low_counts, low_position_m)`` and
    ``(high_counts, high_position_m)``; ACS712: ``i = (counts / full * ref - zero_v) / sensitivity``;
    supply: ``v = counts / full * ref / divider_ratio``."""

    adc_bits: int
    pot_low_counts: float
    pot_low_position_m: float
    pot_high_counts: float
    pot_high_position_m: float
    current_zero_v: float
    current_sensitivity_v_per_a: float
    current_adc_reference_v: float
    supply_divider_ratio: float
    supply_adc_reference_v: float

    def check(self) -> None:
        if not 8 <= self.adc_bits <= 16:
            raise ValueError(f"calibration.adc_bits must be within 8..16, got {self.adc_bits}")
        if self.pot_high_counts == self.pot_low_counts or self.pot_high_position_m == self.pot_low_position_m:
            raise ValueError("calibration.pot: the two points must differ in counts and in position")
        for name in ("current_sensitivity_v_per_a", "current_adc_reference_v", "supply_divider_ratio",
                     "supply_adc_reference_v"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"calibration: {name} must be > 0, got {v}")

    @property
    def full_scale(self) -> int:
        return 2 ** self.adc_bits - 1

    def position_m(self, counts: int) -> float:
        slope = (self.pot_high_position_m - self.pot_low_position_m) / (self.pot_high_counts - self.pot_low_counts)
        return self.pot_low_position_m + (counts - self.pot_low_counts) * slope

    def current_a(self, counts: int) -> float:
        return (counts / self.full_scale * self.current_adc_reference_v - self.current_zero_v) \
            / self.current_sensitivity_v_per_a

    def supply_v(self, counts: int) -> float:
        return counts / self.full_scale * self.supply_adc_reference_v / self.supply_divider_ratio


def calibration_from_params(c: dict) -> RigCalibration:
    """From ``rig.yaml``'s ``calibration`` group."""
    pot, cur, sup = c["pot"], c["current"], c["supply"]
    cal = RigCalibration(int(c["adc_bits"]), float(pot["low_counts"]), float(pot["low_position_m"]),
                         float(pot["high_counts"]), float(pot["high_position_m"]), float(cur["zero_v"]),
                         float(cur["sensitivity_v_per_a"]), float(cur["adc_reference_v"]),
                         float(sup["divider_ratio"]), float(sup["adc_reference_v"]))
    cal.check()
    return cal


class LinkStats:
    """The link's health: frames, CRC errors, frames lost (gaps in the samples' sequence), MCU
    resets, and the round trip from a command sent to the first sample that reports it applied:
    to that sample's own time (the MCU's, on the host's clock: ``round_trips``) and to its
    arrival here (``receipt_round_trips``, which adds this host's scheduling of its reader).
    All times on one clock (the node's)."""

    def __init__(self, window: int = 5000):
        self.samples = 0
        self.lost_frames = 0
        self.mcu_resets = 0
        self.watchdog_trips = 0
        self._last_seq: int | None = None
        self._sent: dict[int, float] = {}
        self._last_applied: int | None = None
        self.round_trips: deque = deque(maxlen=window)
        self.receipt_round_trips: deque = deque(maxlen=window)
        self.last_round_trip_s = float("nan")
        self.last_receipt_round_trip_s = float("nan")
        self._tripped = False

    def restart(self) -> None:
        """A new session (reconnected, MCU reset): its sequence numbers start afresh."""
        self._last_seq = None
        self._sent.clear()
        self._last_applied = None

    def sent(self, seq: int, t_s: float) -> None:
        self._sent[seq] = t_s
        if len(self._sent) > 256:
            for k in list(self._sent)[:128]:
                del self._sent[k]

    def sample(self, s: proto.Sample, t_s: float, sample_time_s: float | None = None) -> None:
        """A sample arrived at ``t_s``; ``sample_time_s``: when the MCU took it (default: ``t_s``)."""
        self.samples += 1
        if self._last_seq is not None:
            gap = (s.seq - self._last_seq - 1) & 0xFFFF
            if gap < 0x8000:
                self.lost_frames += gap
        self._last_seq = s.seq
        if s.last_command_seq != self._last_applied:
            self._last_applied = s.last_command_seq
            sent = self._sent.pop(s.last_command_seq, None)
            if sent is not None:
                self.last_round_trip_s = (t_s if sample_time_s is None else sample_time_s) - sent
                self.round_trips.append(self.last_round_trip_s)
                self.last_receipt_round_trip_s = t_s - sent
                self.receipt_round_trips.append(self.last_receipt_round_trip_s)
        if s.watchdog_tripped and not self._tripped:
            self.watchdog_trips += 1
        self._tripped = s.watchdog_tripped

    def round_trip_percentile_s(self, q: float, receipt: bool = False) -> float:
        values = self.receipt_round_trips if receipt else self.round_trips
        if not values:
            return float("nan")
        xs = sorted(values)
        return xs[min(len(xs) - 1, int(q / 100.0 * len(xs)))]


class RigLink:
    """The serial port to the MCU (pyserial; a pseudo-terminal works as well)."""

    def __init__(self, port: str, baud: int):
        self.port_name, self.baud = port, baud
        self.port = None
        self.reader = proto.FrameReader()
        self.hello: proto.HelloAck | None = None
        self.config: proto.Config | None = None
        self._command_seq = 0
        self.bytes_in = self.bytes_out = 0

    @property
    def is_open(self) -> bool:
        return self.port is not None

    def open(self) -> None:
        import serial
        try:
            self.port = serial.Serial(self.port_name, self.baud, timeout=0.005, write_timeout=0.05)
        except (serial.SerialException, OSError, ValueError) as exc:
            self.port = None
            raise RigError(f"cannot open {self.port_name}: {exc}") from None
        self.reader = proto.FrameReader()

    def discard_input(self) -> None:
        """Drop what the port holds: samples the MCU sent before anyone read them (the port
        buffers seconds of them) are history, not measurements of now."""
        try:
            self.port.reset_input_buffer()
        except (OSError, AttributeError):
            pass
        self.reader.resync()

    def close(self) -> None:
        if self.port is not None:
            try:
                self.port.close()
            except OSError:
                pass
        self.port = None

    def send(self, msg) -> None:
        import serial
        data = proto.encode(msg)
        try:
            self.port.write(data)
        except (serial.SerialException, OSError, AttributeError) as exc:
            raise RigError(f"{self.port_name}: write failed: {exc}") from None
        self.bytes_out += len(data)

    def read(self) -> list:
        """The messages that arrived (waits up to the port's timeout for the first bytes)."""
        import serial
        try:
            data = self.port.read(max(1, self.port.in_waiting))
        except (serial.SerialException, OSError, AttributeError, TypeError) as exc:
            raise RigError(f"{self.port_name}: read failed: {exc}") from None
        self.bytes_in += len(data)
        return self.reader.feed(data)

    def _await(self, kinds, timeout_s: float, what: str):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for msg in self.read():
                if isinstance(msg, kinds):
                    return msg
        raise RigError(f"{self.port_name}: no {what} from the MCU within {timeout_s:g} s "
                       f"({self.reader.frames} frames, {self.reader.bad_frames} bad)")

    def handshake(self, config: proto.Config, timeout_s: float) -> proto.HelloAck:
        """HELLO, check the version in HELLO_ACK, CONFIG, wait for CONFIG_ACK."""
        try:
            self.port.reset_input_buffer()
        except (OSError, AttributeError):
            pass
        self.send(proto.Hello(proto.PROTOCOL_VERSION))
        ack = self._await((proto.HelloAck,), timeout_s, "HELLO_ACK")
        if ack.version != proto.PROTOCOL_VERSION:
            raise RigError(f"the MCU on {self.port_name} speaks rig protocol version {ack.version}, this host "
                           f"version {proto.PROTOCOL_VERSION}: update the firmware or the host")
        self.hello = ack
        return self.configure(config, timeout_s)

    def configure(self, config: proto.Config, timeout_s: float) -> proto.HelloAck:
        self.send(config)
        got = self._await((proto.ConfigAck, proto.Fault), timeout_s, "CONFIG_ACK")
        if isinstance(got, proto.Fault):
            raise RigError(f"the MCU refused the configuration {config} "
                           f"({proto.FAULT_CODES.get(got.code, got.code)})")
        self.config = config
        return self.hello

    @property
    def next_command_seq(self) -> int:
        """The sequence number the next :meth:`command` will carry."""
        return (self._command_seq + 1) & 0xFFFF

    def command(self, enable: bool, duty: float, answers_sample_seq: int, release_latch: bool = False) -> int:
        """Send a COMMAND (duty: signed fraction of the supply; ``release_latch``: the MCU cuts the
        holding magnet's supply); returns its sequence number."""
        self._command_seq = self.next_command_seq
        q = int(round(max(-1.0, min(1.0, duty)) * proto.Q15)) if enable else 0
        bits = (proto.CMD_ENABLE if enable else 0) | (proto.CMD_RELEASE_LATCH if release_latch else 0)
        self.send(proto.Command(self._command_seq, bits, q, answers_sample_seq & 0xFFFF))
        return self._command_seq


@dataclass(frozen=True)
class RigParams:
    """``config/rig.yaml``'s ``rig`` section, checked (the ``rig`` node's parameters)."""

    port: str
    baud: int
    handshake_timeout_s: float
    link_timeout_s: float
    reconnect_period_s: float
    control_period_s: float
    watchdog_ms: int
    brake_ms: int
    pwm_frequency_hz: int
    duty_limit: float
    realtime_fifo_priority: int
    autostart: bool
    diagnostics_period_s: float
    calibration: RigCalibration
    state_every_n: int
    stop_flush_s: float

    @property
    def mcu_config(self) -> proto.Config:
        return proto.Config(int(round(self.control_period_s * 1e6)), self.watchdog_ms, self.brake_ms,
                            self.pwm_frequency_hz, int(round(self.duty_limit * proto.Q15)))


def parse_rig_params(raw: dict) -> RigParams:
    from parkact_common.params_io import ParameterError, Reader
    r = Reader(raw)
    port = r.raw("port")
    if not isinstance(port, str) or not port:
        raise ParameterError("parameter 'port' must name a serial device or the emulator's link")
    c = r.sub("calibration")
    pot, cur, sup = c.sub("pot"), c.sub("current"), c.sub("supply")
    try:
        cal = RigCalibration(c.integer("adc_bits", 8, 16), pot.number("low_counts", 0, 65535),
                             pot.number("low_position_m", -1.0, 1.0), pot.number("high_counts", 0, 65535),
                             pot.number("high_position_m", -1.0, 1.0), cur.number("zero_v", 0.0, 10.0),
                             cur.positive("sensitivity_v_per_a"), cur.positive("adc_reference_v"),
                             sup.positive("divider_ratio"), sup.positive("adc_reference_v"))
        cal.check()
    except ValueError as exc:
        raise ParameterError(str(exc)) from None
    return RigParams(port, r.integer("baud", 9600, 12_000_000), r.number("handshake_timeout_s", 0.01, 60.0),
                     r.number("link_timeout_s", 0.002, 10.0), r.number("reconnect_period_s", 0.01, 60.0),
                     r.number("control_period_s", 1e-4, 0.1), r.integer("watchdog_ms", 1, 10000),
                     r.integer("brake_ms", 0, 10000), r.integer("pwm_frequency_hz", 1000, 100000),
                     r.number("duty_limit", 0.0, 1.0, lo_open=True), r.integer("realtime_fifo_priority", 0, 99),
                     r.boolean("autostart"), r.positive("diagnostics_period_s"), cal,
                     r.integer("state_every_n", 1, 1000), r.number("stop_flush_s", 0.0, 10.0))


class McuClock:
    """The MCU's sample times on the host's clock: ``stamp = mcu_time + offset``.

    The offset follows the smallest ``arrival - mcu_time`` seen (the sample that came with the
    least delay), allowed to creep up by ``drift`` (s/s) for the two clocks' drift, and it moves
    by at most ``slew`` of the MCU's interval per sample: the stamps keep the MCU's spacing to
    within that fraction (``fast_slew`` while the stamps run ahead of the arrivals). (Stamped
    with their arrival, two samples read out of the port in one go are microseconds apart: a
    period's travel in microseconds, which the controller's position-rate check rightly takes
    for a broken sensor.) Give it a monotonic clock (a stepped wall clock would read as a changed delay); the
    32-bit microseconds are unwrapped.

    A session's first offset is taken from the newest sample of the first read
    (:meth:`start_from`), not its oldest: after a (re)start the first read may bring a backlog
    (the reader descheduled while a reset MCU began streaming), and the oldest sample's delay,
    taken as the offset, then came down at ``fast_slew``: the host's clock ran at 70 % of the
    MCU's for seconds (a shift after an MCU reset, 107 ms on the MCU, stamped 63 ms).
    """

    def __init__(self, drift: float = 1e-4, slew: float = 0.05, fast_slew: float = 0.3):
        self.drift, self.slew, self.fast_slew = drift, slew, fast_slew
        self.restart()

    def restart(self) -> None:
        self._last_raw: int | None = None
        self._us = 0
        self._offset_s: float | None = None
        self._target_s = 0.0
        self._last_arrival = 0.0
        self._first: tuple[int, float] | None = None

    @property
    def started(self) -> bool:
        """Whether this session's offset exists (a sample has been stamped since :meth:`restart`)."""
        return self._offset_s is not None

    def start_from(self, newest_mcu_time_us: int, arrival_s: float) -> None:
        """Before a session's first :meth:`stamp_s`: the newest sample of the read that brought
        it (its least delayed), which sets the first offset; the older ones then keep the MCU's
        spacing, stamped before their arrival."""
        if not self.started:
            self._first = (newest_mcu_time_us, arrival_s)

    def stamp_s(self, mcu_time_us: int, arrival_s: float) -> float:
        step_s = 0.0
        if self._last_raw is not None:
            step_us = (mcu_time_us - self._last_raw) & 0xFFFFFFFF
            self._us += step_us
            step_s = step_us * 1e-6
        else:
            self._us = mcu_time_us
        self._last_raw = mcu_time_us
        mcu_s = self._us * 1e-6
        d = arrival_s - mcu_s
        if self._offset_s is None:
            if self._first is not None:
                newest_us, newest_arrival_s = self._first
                d = newest_arrival_s - (self._us + ((newest_us - mcu_time_us) & 0xFFFFFFFF)) * 1e-6
            self._offset_s = self._target_s = d
        else:
            self._target_s = min(d, self._target_s + self.drift * max(0.0, arrival_s - self._last_arrival))
            # a stamp after its sample's arrival (the offset still above this delay) comes down
            # faster, still keeping 70 % of the MCU's spacing (a hard cut to the arrival
            # squeezed two samples together: a position "faster than the mechanism")
            limit = (self.fast_slew if d < self._offset_s else self.slew) * step_s
            self._offset_s += max(-limit, min(limit, self._target_s - self._offset_s))
        self._last_arrival = arrival_s
        return mcu_s + self._offset_s
