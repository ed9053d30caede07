"""A virtual shifter and vehicle ECU on the CAN bus, without ROS: what ``parkact can-shifter``
runs by hand and the fault matrix's CAN rows run by script.

It sends ``SHIFTER_REQUEST`` and ``VEHICLE_STATE`` at their DBC cycle times, E2E protected, and
reads the actuator's ``ACTUATOR_STATUS``. Commands (one text line each) change what it sends:

  P | notP | R | N | D     the lever            B / B0 / B1    brake toggle / released / pressed
  + / - / speed KPH       the speed (+- 5)      ign / ign0 / ign1   ignition toggle / off / on
  invalid SIGNAL          speed|brake|ignition flagged invalid (valid SIGNAL: again valid)
  corrupt | repeat | jump | short [GEAR]   the next shifter frame with a bad CRC, the counter
                          of the last good frame again, a skipped counter, a wrong length (the bridge must refuse it); with
                          GEAR, that frame alone carries it and the lever stays (one line: no
                          good frame can go between the lever moved and back)
  silent | resume         stop / resume the vehicle frames
  mute | unmute           stop / resume the shifter frames
  babble N                N spoiled shifter frames, one a millisecond (a babbling node)
"""
from __future__ import annotations

import time
from dataclasses import dataclass

from .can_codec import Receiver, Sender, load_dbc, received_monotonic_s

GEARS = {"P": 0, "notP": 1, "R": 2, "N": 3, "D": 4}
_SPOILS = ("corrupt", "repeat", "jump", "short")
_VALID = {"speed": "SpeedValid", "brake": "BrakeValid", "ignition": "IgnitionValid"}


@dataclass(frozen=True)
class StatusFrame:
    gear: int
    state: int
    faults: int
    position_mm: float


class VirtualEcu:
    """The shifter's lever and the vehicle's signals, and the frames that carry them.

    Parameters
    ----------
    bus : can.BusABC
        Where the frames go (``can_codec.open_bus``).
    lever : str
        The lever at the start (a key of ``GEARS``).
    brake : bool
        The brake pressed at the start.
    speed_kph : float
        The vehicle speed at the start, + forward.
    """

    def __init__(self, bus, lever: str = "P", brake: bool = False, speed_kph: float = 0.0, db=None):
        self.bus = bus
        self.db = db or load_dbc()
        self.shifter = Sender(self.db, "SHIFTER_REQUEST")
        self.vehicle = Sender(self.db, "VEHICLE_STATE")
        self._status_rx = Receiver(self.db, ("ACTUATOR_STATUS",))
        self.lever = GEARS[lever]
        self.signals = {"VehicleSpeed": speed_kph, "BrakePressed": int(brake), "IgnitionOn": 1,
                        "SpeedValid": 1, "BrakeValid": 1, "IgnitionValid": 1}
        self.spoil: str | None = None
        self.spoil_gear: int | None = None            # the gear the spoiled frame alone carries
        # a repeat repeats the counter of the last frame a receiver could read (CRC and length
        # good): one right after a corrupt frame repeated the corrupt one's counter, never read,
        # and was the next in sequence to the bridge
        self._readable_counter = self.shifter.counter
        self.silent = self.muted = False
        self.babble = 0
        self._req_period_s = self.db.get_message_by_name("SHIFTER_REQUEST").cycle_time * 1e-3
        self._veh_period_s = self.db.get_message_by_name("VEHICLE_STATE").cycle_time * 1e-3
        self._next_req_s = self._next_veh_s = None
        self.status: StatusFrame | None = None
        self.sent = {"SHIFTER_REQUEST": 0, "VEHICLE_STATE": 0, "spoiled": 0}

    def command(self, line: str) -> None:
        """Apply one command line (module doc); raises ``ValueError`` for an unknown one."""
        word, _, arg = line.strip().partition(" ")
        v = self.signals
        if word in GEARS:
            self.lever = GEARS[word]
        elif word in ("B", "B0", "B1"):
            v["BrakePressed"] = 1 - v["BrakePressed"] if word == "B" else int(word[1])
        elif word in ("+", "-"):
            v["VehicleSpeed"] += 5.0 if word == "+" else -5.0
        elif word == "speed":
            v["VehicleSpeed"] = float(arg)
        elif word in ("ign", "ign0", "ign1"):
            v["IgnitionOn"] = 1 - v["IgnitionOn"] if word == "ign" else int(word[3])
        elif word in ("invalid", "valid") and arg in _VALID:
            v[_VALID[arg]] = int(word == "valid")
        elif word in _SPOILS:
            if arg and arg not in GEARS:
                raise ValueError(f"unknown gear {arg!r} in {line.strip()!r} (one of {', '.join(GEARS)})")
            self.spoil, self.spoil_gear = word, (GEARS[arg] if arg else None)
        elif word in ("silent", "resume"):
            self.silent = word == "silent"
        elif word in ("mute", "unmute"):
            self.muted = word == "mute"
            self._next_req_s = None                   # no burst of the frames not sent
        elif word == "babble":
            self.babble = int(arg or 100)
        else:
            raise ValueError(f"unknown command {line.strip()!r}")

    def poll(self, now_s: float) -> None:
        """Send what is due at ``now_s`` (monotonic s): a babbled frame, the shifter's and the
        vehicle's frames at their cycles. Call it at least every millisecond."""
        if self.babble:
            self.babble -= 1
            # another gear than the lever's, in a spoiled CRC: the bridge must refuse it
            other = GEARS["notP"] if self.lever == GEARS["P"] else GEARS["P"]
            junk = bytearray(self.shifter.encode({"GearRequest": other}))
            junk[-1] ^= 0x5A
            self._send(self.shifter.frame_id, bytes(junk))
            self.sent["spoiled"] += 1
        if self._next_req_s is None:
            self._next_req_s = now_s
        if self._next_veh_s is None:
            self._next_veh_s = now_s
        if now_s >= self._next_req_s and not self.muted:
            self._next_req_s += self._req_period_s
            if self.spoil == "repeat":
                self.shifter.counter = (self._readable_counter - 1) % 16
            elif self.spoil == "jump":
                self.shifter.counter = (self.shifter.counter + 3) % 16
            gear = self.lever if self.spoil_gear is None else self.spoil_gear   # (set only with a spoil)
            data = bytearray(self.shifter.encode({"GearRequest": gear}))
            if self.spoil == "corrupt":
                data[0] ^= 0x01
            elif self.spoil == "short":
                data = data[:-1]
            if self.spoil:
                self.sent["spoiled"] += 1
            if self.spoil not in ("corrupt", "short"):
                self._readable_counter = self.shifter.counter
            self.spoil = self.spoil_gear = None
            self._send(self.shifter.frame_id, bytes(data))
            self.sent["SHIFTER_REQUEST"] += 1
        if now_s >= self._next_veh_s:
            self._next_veh_s += self._veh_period_s
            if not self.silent:
                self._send(self.vehicle.frame_id, self.vehicle.encode(self.signals))
                self.sent["VEHICLE_STATE"] += 1

    def receive(self, timeout_s: float) -> StatusFrame | None:
        """Wait up to ``timeout_s`` for a frame; a good status frame becomes :attr:`status` and
        is returned when it differs from the one before. A frame that waited in the receive
        buffer past its stale time is refused as late (:class:`can_codec.Receiver`)."""
        frame = self.bus.recv(timeout=timeout_s)
        if frame is None:
            return None
        now_s = time.monotonic()
        v = self._status_rx.check(frame.arbitration_id, bytes(frame.data),
                                  received_monotonic_s(frame.timestamp, now_s, time.time()), now_s)
        if not v.ok:
            return None
        s = StatusFrame(int(v.signals["Gear"]), int(v.signals["State"]), int(v.signals["Faults"]),
                        float(v.signals["Position"]))
        changed = self.status is None or (s.gear, s.state, s.faults) != (self.status.gear, self.status.state,
                                                                           self.status.faults)
        self.status = s
        return s if changed else None

    def _send(self, frame_id: int, data: bytes) -> None:
        import can
        self.bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))


class EcuThread:
    """A :class:`VirtualEcu` polled every millisecond on a thread of its own (wall clock);
    commands posted from elsewhere are applied in order before the next frames."""

    def __init__(self, ecu: VirtualEcu, period_s: float = 1e-3):
        import queue
        import threading
        self.ecu = ecu
        self.period_s = period_s
        self._commands: queue.Queue = queue.Queue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="virtual_ecu", daemon=True)

    def start(self) -> "EcuThread":
        self._thread.start()
        return self

    def post(self, line: str) -> None:
        self._commands.put(line)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def _run(self) -> None:
        import queue
        while not self._stop.is_set():
            while True:
                try:
                    self.ecu.command(self._commands.get_nowait())
                except queue.Empty:
                    break
            now = time.monotonic()
            self.ecu.poll(now)
            self.ecu.receive(self.period_s)
