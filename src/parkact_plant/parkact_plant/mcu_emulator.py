"""``parkact mcu-emulator`` / ``ros2 run parkact_plant mcu_emulator``: the rig's MCU and its
actuator, emulated behind a pseudo-terminal, for the ``rig`` node to talk to without hardware.

The MCU is the firmware's own C code (:mod:`parkact_plant.firmware`), ticked once per control
period on the wall clock; the actuator behind its HAL is the plant core (:class:`Plant`): the
PWM duty and bridge state the firmware sets drive it, its sensors' raw counts are what the
firmware's ADC reads. Between the firmware and the pty sits a wire that can misbehave on
purpose: corrupted bytes, dropped frames, latency, an MCU reset, the cable unplugged and
plugged back (the pty closed and reopened at the same path), a firmware of another protocol
version. Set them on the command line, or at run time as lines on stdin::

    corrupt 0.01      drop 0.001      latency 0.002      garbage 500
    reset             unplug [S]      replug             version N      status      quit
    figures           (writes the ``--figures`` file now, as at exit: the ticks so far)

What the MCU does (bridge changes, watchdog trips, resets, the link) is printed as it
happens, stamped with the emulator's time: its trace. No ROS here.
"""
from __future__ import annotations

import argparse
import os
import queue
import random
import select
import signal
import sys
import threading
import time
import tty
from dataclasses import dataclass
from pathlib import Path

from parkact_common.config import config_path
from parkact_common.deadline import Deadlines, set_fifo_priority
from parkact_common.params_io import ParameterError, load_params

from . import kernel as K
from . import rig_protocol as proto
from .firmware import ADC_CURRENT, ADC_POT, ADC_SUPPLY, Firmware
from .params import load_plant_params
from .plant import Plant

NODE = "mcu_emulator"


@dataclass
class WireFaults:
    """What the wire does to the bytes, each direction: ``corrupt_rate`` per byte, ``drop_rate``
    per frame, ``latency_s`` added; ``report_version``: HELLO_ACKs claim this protocol version."""

    corrupt_rate: float = 0.0
    drop_rate: float = 0.0
    latency_s: float = 0.0
    report_version: int | None = None

    def check(self) -> None:
        for name in ("corrupt_rate", "drop_rate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ParameterError(f"{name} must be within [0, 1], got {v}")
        if not 0.0 <= self.latency_s <= 1.0:
            raise ParameterError(f"latency_s must be within [0, 1] s, got {self.latency_s}")


def _corrupt(data: bytes, rate: float, rng: random.Random) -> tuple[bytes, int]:
    if rate <= 0.0 or not data:
        return data, 0
    out, n = bytearray(data), 0
    for i in range(len(out)):
        if rng.random() < rate:
            out[i] ^= 1 << rng.randrange(8)
            n += 1
    return bytes(out), n


class McuEmulator:
    """The MCU (firmware), the actuator (plant core) and the wire, behind the pty ``link``."""

    def __init__(self, link: Path, plant: Plant, faults: WireFaults, default_period_s: float, baud: int,
                 seed: int = 1, out=sys.stdout):
        self.link = Path(link)
        self.plant = plant
        self.faults = faults
        self.default_period_s = default_period_s
        self.baud = baud
        self.rng = random.Random(seed)
        self.out = out
        self.t0 = time.perf_counter()
        self.master = self.slave = None
        self.unplugged_until: float | None = None
        self._rx_buf = bytearray()
        self._rx: list[tuple[float, bytes]] = []       # (read time, bytes), for the tick after it
        self._tx: list[tuple[float, bytes]] = []       # (release time, bytes)
        self.bytes_in = self.bytes_out = self.corrupted = self.dropped = 0
        self._now_us = 0
        self.deadlines = None
        self.figures_path: str | None = None     # where the ``figures`` command writes them
        self.fw = Firmware(self._adc, self._time_us, self._on_write)
        self.commands = queue.Queue()
        self._bridge = self.fw.bridge
        self._tripped = False
        self._configured = False

    # ---------------------------------------------------------------- the HAL
    def _time_us(self) -> int:
        # the MCU's timer: the current tick's deadline, not when this process got to run it (a
        # board's timer interrupt comes on time; an emulator descheduled for a while catches up
        # with ticks back to back, which must still read a period apart)
        return self._now_us

    def _adc(self, channel: int) -> int:
        p, s = self.plant, self.plant.state
        if channel == ADC_POT:
            return p.position_sensor.counts(float(s[K.S_R]))
        if channel == ADC_CURRENT:
            return p.current_sensor.counts(float(s[K.S_I]))
        if channel == ADC_SUPPLY:
            return p.supply_sensor.counts(p.supply_voltage_v)
        return 0

    def _on_write(self, frame: bytes) -> None:
        """A frame from the firmware's UART, onto the wire."""
        if self.faults.report_version is not None and frame:
            try:
                msg = proto.unpack(proto.decode_frame(frame[:-1]))
                if isinstance(msg, proto.HelloAck):
                    frame = proto.encode(proto.HelloAck(self.faults.report_version, msg.board_id, msg.adc_bits,
                                                        msg.firmware_build))
            except proto.FrameError:
                pass
        if self.faults.drop_rate and self.rng.random() < self.faults.drop_rate:
            self.dropped += 1
            return
        frame, n = _corrupt(frame, self.faults.corrupt_rate, self.rng)
        self.corrupted += n
        self._tx.append((time.perf_counter() + self.faults.latency_s, frame))

    # ---------------------------------------------------------------- the pty
    def plug(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        tmp = self.link.with_name(self.link.name + ".tmp")
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(os.ttyname(self.slave))
        os.replace(tmp, self.link)                 # atomically: a host reopening finds the new one
        self.unplugged_until = None
        self._rx_buf.clear()
        self._rx.clear()
        self._tx.clear()

    def unplug(self, for_s: float | None = None) -> None:
        for fd in (self.master, self.slave):
            if fd is not None:
                os.close(fd)
        self.master = self.slave = None
        self.unplugged_until = time.perf_counter() + for_s if for_s else float("inf")

    def close(self) -> None:
        self.unplug()
        try:
            if self.link.is_symlink():
                self.link.unlink()
        except OSError:
            pass

    def poll(self) -> bool:
        """Bytes that have come, stamped with now: a tick takes only those read before its time.

        (A UART's bytes reach the MCU as they arrive; here they wait in the pty until read. Read
        while waiting for the next tick, they are stamped within a poll of their arrival. After
        the emulator was descheduled, the ticks it catches up on carry their own past times, and
        a command read now must not be applied at one of them: the rig node would see it
        applied before it was sent.)"""
        data = self._read()
        if data:
            self._rx.append((time.perf_counter(), data))
        return bool(data)

    def _wait_input(self, timeout_s: float) -> None:
        """Until bytes come (read and stamped at once) or ``timeout_s`` has passed. (Polled in
        the last 0.2 ms before each tick instead, the emulator spun a fifth of a core at the
        highest priority on the host, and the host's real-time loop lost that.)"""
        if self.master is None:
            time.sleep(timeout_s)
            return
        try:
            readable = select.select([self.master], [], [], timeout_s)[0]
        except (OSError, ValueError):
            readable = []
        if readable and not self.poll():
            time.sleep(timeout_s)        # readable with nothing to read: nobody has the other end (EIO)

    def _read(self) -> bytes:
        if self.master is None:
            return b""
        chunks = []
        while True:
            try:
                chunk = os.read(self.master, 4096)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:                     # EIO: nobody has the other end open
                break
            if not chunk:
                break
            chunks.append(chunk)
        return b"".join(chunks)

    def _flush(self, now: float) -> None:
        if self.master is None:
            self._tx.clear()
            return
        ready = [f for t, f in self._tx if t <= now]
        if not ready:
            return
        self._tx = [(t, f) for t, f in self._tx if t > now]
        data = b"".join(ready)
        try:
            os.write(self.master, data)
            self.bytes_out += len(data)
        except BlockingIOError:
            pass                                # the host does not read: the bytes are lost, as on a UART
        except OSError:
            pass

    # ---------------------------------------------------------------- the loop
    def t_s(self) -> float:
        return time.perf_counter() - self.t0

    def say(self, text: str) -> None:
        print(f"t={self.t_s():.4f} s: {text}", file=self.out, flush=True)

    def step(self, period_s: float, deadline_s: float | None = None) -> None:
        """One control period: bytes in (those read before the tick's time), the actuator on with
        the bridge as set, the MCU's tick (``deadline_s``: its time on ``perf_counter``; None:
        now, with every byte read so far)."""
        now = time.perf_counter()
        self._now_us = int(((now if deadline_s is None else deadline_s) - self.t0) * 1e6)
        if self.unplugged_until is not None and now >= self.unplugged_until:
            self.plug()
            self.say(f"replugged at {self.link}")
        self.poll()
        tick_s = float("inf") if deadline_s is None else deadline_s
        ready = [d for t, d in self._rx if t <= tick_s]
        if ready:
            self._rx = [(t, d) for t, d in self._rx if t > tick_s]
        data = b"".join(ready)
        if data:
            self.bytes_in += len(data)
            data, n = _corrupt(data, self.faults.corrupt_rate, self.rng)
            self.corrupted += n
            self.fw.rx(data)
        bridge, duty, release = self.fw.bridge, self.fw.duty_q15, self.fw.latch_released
        if bridge == proto.BRIDGE_DRIVE:
            self.plant.step(period_s, duty / proto.Q15 * self.plant.supply_voltage_v, True, release)
        elif bridge == proto.BRIDGE_BRAKE:
            self.plant.step(period_s, 0.0, True, release)          # low sides on: the armature shorted
        else:
            self.plant.step(period_s, 0.0, False, release)
        self.fw.tick()
        self._trace()
        self._flush(time.perf_counter())

    def _trace(self) -> None:
        fw = self.fw
        if fw.configured != self._configured:
            self._configured = fw.configured
            self.say(f"configured: period {fw.period_us} us" if fw.configured else "unconfigured")
        tripped = fw.watchdog_tripped
        if tripped and not self._tripped:
            self.say("watchdog: no command in time, bridge brake")
        elif self._tripped and not tripped:
            self.say("watchdog: commands back")
        self._tripped = tripped
        if fw.bridge != self._bridge:
            self.say(f"bridge {proto.BRIDGE_NAMES[self._bridge]} -> {proto.BRIDGE_NAMES[fw.bridge]}")
            self._bridge = fw.bridge

    def handle(self, line: str) -> bool:
        """A run-time command (see the module's docstring); False to stop."""
        words = line.split()
        if not words:
            return True
        cmd, args = words[0], words[1:]
        try:
            if cmd == "quit":
                return False
            if cmd == "corrupt":
                self.faults.corrupt_rate = float(args[0])
            elif cmd == "drop":
                self.faults.drop_rate = float(args[0])
            elif cmd == "latency":
                self.faults.latency_s = float(args[0])
            elif cmd == "version":
                self.faults.report_version = int(args[0])
            elif cmd == "garbage":
                n = int(args[0]) if args else 256
                self._tx.append((time.perf_counter(), bytes(self.rng.randrange(256) for _ in range(n))))
            elif cmd == "reset":
                self._now_us = int(self.t_s() * 1e6)
                self.fw.reset()
                self.say("MCU reset")
                return True
            elif cmd == "unplug":
                self.unplug(float(args[0]) if args else None)
                self.say("unplugged" + (f" for {args[0]} s" if args else ""))
                return True
            elif cmd == "replug":
                self.plug()
                self.say(f"replugged at {self.link}")
                return True
            elif cmd == "status":
                self.say(self.status())
                return True
            elif cmd == "figures":
                if self.figures_path is None:
                    self.say("no --figures file to write")
                else:
                    self.write_figures()
                    self.say(f"figures written to {self.figures_path}")
                return True
            else:
                self.say(f"unknown command {cmd!r}")
                return True
            self.faults.check()
            self.say(f"wire: {self.faults}")
        except (IndexError, ValueError, ParameterError) as exc:
            self.say(f"bad command {line.strip()!r}: {exc}")
        return True

    def figures(self) -> dict:
        """The MCU's tick figures (:meth:`Deadlines.figures`) and the wire's counts."""
        return {"ticks": self.deadlines.figures() if self.deadlines else {}, "bytes_in": self.bytes_in,
                "bytes_out": self.bytes_out, "corrupted": self.corrupted, "dropped": self.dropped,
                "wall_s": self.t_s()}

    def write_figures(self) -> None:
        import json
        tmp = f"{self.figures_path}.tmp"
        with open(tmp, "w") as f:
            json.dump(self.figures(), f)
        os.replace(tmp, self.figures_path)        # (a reader never sees half a file)

    def status(self) -> str:
        wall = max(self.t_s(), 1e-9)
        return (f"bridge {proto.BRIDGE_NAMES[self.fw.bridge]}, faults 0x{self.fw.faults:04x}, bad frames in "
                f"{self.fw.frames_bad}, bytes in {self.bytes_in} out {self.bytes_out}, corrupted {self.corrupted}, "
                f"dropped {self.dropped}, link utilisation out {self.bytes_out * 10 / wall / self.baud:.1%}"
                + (f"; ticks: {self.deadlines.summary()}" if self.deadlines else ""))

    def run(self, stop: threading.Event) -> None:
        import gc
        gc.collect()
        gc.freeze()                                   # (a full collection would stall the MCU's ticks)
        period = self.default_period_s
        deadlines = Deadlines(period, max_catch_up=5)
        while not stop.is_set():
            while True:
                try:
                    line = self.commands.get_nowait()
                except queue.Empty:
                    break
                if not self.handle(line):
                    stop.set()
            wanted = (self.fw.period_us * 1e-6) if self.fw.configured else self.default_period_s
            if abs(wanted - period) > 1e-9:
                period = wanted
                deadlines = Deadlines(period, max_catch_up=5)
            until = deadlines.until_next()
            if until > 0.0:
                self._wait_input(until)
                continue
            late = deadlines.lateness()
            self.step(period, deadlines.next_s)
            deadlines.done(late)
            self.deadlines = deadlines


def load_emulator_params(files=None) -> dict:
    raw = load_params(list(files or [config_path("rig.yaml")]), NODE)
    return raw


def main(argv=None, prog="mcu_emulator") -> int:
    cfg = load_emulator_params()
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    ap.add_argument("--pty", default=cfg["pty"], help=f"the link's path, a symlink to the pty (default {cfg['pty']})")
    ap.add_argument("--baud", type=int, default=int(cfg["baud"]), help="the baud rate the link budget is counted at")
    ap.add_argument("--params", action="append", default=[], help="plant parameter files over config/plant.yaml")
    ap.add_argument("--corrupt-rate", type=float, default=float(cfg["corrupt_rate"]), help="per byte, each way")
    ap.add_argument("--drop-rate", type=float, default=float(cfg["drop_rate"]), help="per frame, MCU to host")
    ap.add_argument("--latency-s", type=float, default=float(cfg["latency_s"]))
    ap.add_argument("--report-version", type=int, default=None, help="HELLO_ACKs claim this protocol version")
    ap.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0: until stopped)")
    ap.add_argument("--seed", type=int, default=int(cfg["seed"]))
    ap.add_argument("--figures", metavar="JSON", help="on exit, write the MCU's tick figures and the wire's counts here")
    args = ap.parse_args(argv)
    from parkact_common.parent import die_with_parent
    die_with_parent()                         # started by a command: ends with it
    faults = WireFaults(args.corrupt_rate, args.drop_rate, args.latency_s, args.report_version)
    try:
        faults.check()
        plant = Plant(load_plant_params(args.params))
    except (ParameterError, ValueError) as exc:
        print(f"parkact mcu-emulator: {exc}", file=sys.stderr)
        return 2
    period_s = float(load_params([config_path("controller.yaml")], "controller")["control_period_s"])
    Plant(plant.params).step(period_s, 0.0, False)       # compile the kernel now (numba), not in the first tick
    emu = McuEmulator(Path(args.pty), plant, faults, period_s, args.baud, args.seed)
    emu.figures_path = args.figures
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, lambda *_: stop.set())

    def read_stdin():
        for line in sys.stdin:
            emu.commands.put(line)
        # stdin closed (a terminal's ^D, or none given): keep running until a signal
    if sys.stdin is not None and not sys.stdin.closed:
        threading.Thread(target=read_stdin, daemon=True).start()
    if args.duration > 0:
        threading.Timer(args.duration, stop.set).start()
    note = set_fifo_priority(int(cfg["fifo_priority"]))
    emu.plug()
    emu.say(f"MCU emulator on {args.pty} -> {os.ttyname(emu.slave)} ({note}), firmware {emu.fw.lib._name}")
    try:
        emu.run(stop)
    finally:
        emu.say("stopped: " + emu.status())
        emu.close()
        if args.figures:
            emu.write_figures()
    return 0


if __name__ == "__main__":
    sys.exit(main())
