"""``parkact can-shifter``: a virtual shifter and vehicle ECU on the CAN bus, to drive the stack
by hand (or a test by script) through ``can_bridge``.

It sends ``SHIFTER_REQUEST`` and ``VEHICLE_STATE`` at their DBC cycle times, E2E protected, and
prints each change of the actuator's ``ACTUATOR_STATUS``. Lines on stdin change what it sends:

  P | notP | R | N | D     the lever            B / B0 / B1    brake toggle / released / pressed
  + / - / speed KPH       the speed (+- 5)      ign / ign0 / ign1   ignition toggle / off / on
  invalid SIGNAL          speed|brake|ignition flagged invalid (valid SIGNAL: again valid)
  corrupt | repeat | jump | short   the next shifter frame with a bad CRC, a repeated or
                          skipped counter, a wrong length (the bridge must refuse it)
  silent | resume         stop / resume the vehicle frames
  mute | unmute           stop / resume the shifter frames
  babble N                N spoiled shifter frames, one a millisecond (a babbling node)   quit
"""
from __future__ import annotations

import queue
import sys
import threading
import time

GEARS = {"P": 0, "notP": 1, "R": 2, "N": 3, "D": 4}


def add_parsers(sub) -> None:
    p = sub.add_parser("can-shifter", help="a virtual shifter and vehicle ECU on CAN (keys on stdin)")
    p.add_argument("--interface", default=None, help="python-can interface (default: config/can_bridge.yaml)")
    p.add_argument("--channel", default=None)
    p.add_argument("--port", type=int, default=None, help="udp_multicast port")
    p.add_argument("--gear", default="P", choices=sorted(GEARS))
    p.add_argument("--brake", action="store_true", help="start with the brake pressed")
    p.add_argument("--speed", type=float, default=0.0, help="km/h, + forward")
    p.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0: at quit/EOF)")
    p.set_defaults(func=cmd_can_shifter)


def _defaults(args):
    from parkact_common.config import config_path
    from parkact_common.params_io import load_params
    raw = load_params([config_path("can_bridge.yaml")], "can_bridge")
    return (args.interface or raw["interface"], args.channel or str(raw["channel"]),
            args.port or int(raw["port"]))


def cmd_can_shifter(args) -> int:
    import can

    from parkact_selector.can_bridge import open_bus
    from parkact_selector.can_codec import Receiver, Sender, load_dbc
    interface, channel, port = _defaults(args)
    try:
        bus = open_bus(interface, channel, port)
    except Exception as exc:
        print(f"parkact can-shifter: cannot open {interface} {channel}: {exc}", file=sys.stderr)
        return 2
    db = load_dbc()
    shifter, vehicle = Sender(db, "SHIFTER_REQUEST"), Sender(db, "VEHICLE_STATE")
    status_rx = Receiver(db, ("ACTUATOR_STATUS",))
    lever = GEARS[args.gear]
    veh = {"VehicleSpeed": args.speed, "BrakePressed": int(args.brake), "IgnitionOn": 1,
           "SpeedValid": 1, "BrakeValid": 1, "IgnitionValid": 1}
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x.strip()) for x in sys.stdin] + [lines.put("quit")],
                     daemon=True).start()
    spoil, silent, muted, babble, last_status = None, False, False, 0, None
    t0 = time.monotonic()
    next_req = next_veh = t0
    print(f"can-shifter on {interface} {channel}: lever {args.gear}, brake {'on' if args.brake else 'off'}, "
          f"{args.speed:g} km/h", flush=True)
    try:
        while args.duration <= 0 or time.monotonic() - t0 < args.duration:
            try:
                cmd = lines.get_nowait()
            except queue.Empty:
                cmd = None
            if cmd:
                word, _, arg = cmd.partition(" ")
                if word == "quit":
                    break
                if word in GEARS:
                    lever = GEARS[word]
                elif word in ("B", "B0", "B1"):
                    veh["BrakePressed"] = 1 - veh["BrakePressed"] if word == "B" else int(word[1])
                elif word in ("+", "-"):
                    veh["VehicleSpeed"] += 5.0 if word == "+" else -5.0
                elif word == "speed":
                    veh["VehicleSpeed"] = float(arg)
                elif word in ("ign", "ign0", "ign1"):
                    veh["IgnitionOn"] = 1 - veh["IgnitionOn"] if word == "ign" else int(word[3])
                elif word in ("invalid", "valid"):
                    veh[{"speed": "SpeedValid", "brake": "BrakeValid", "ignition": "IgnitionValid"}[arg]] = int(word == "valid")
                elif word in ("corrupt", "repeat", "jump", "short"):
                    spoil = word
                elif word in ("silent", "resume"):
                    silent = word == "silent"
                elif word in ("mute", "unmute"):
                    muted = word == "mute"
                    next_req = time.monotonic()            # no burst of the frames not sent
                elif word == "babble":
                    babble = int(arg or 100)
                else:
                    print(f"can-shifter: unknown command {cmd!r}", flush=True)
                    continue
                print(f"can-shifter: {cmd}", flush=True)
            now = time.monotonic()
            if babble:
                babble -= 1
                junk = bytearray(shifter.encode({"GearRequest": 1}))
                junk[-1] ^= 0x5A                         # a spoiled CRC: the bridge must refuse it
                bus.send(can.Message(arbitration_id=shifter.frame_id, data=bytes(junk), is_extended_id=False))
                time.sleep(0.001)
            if now >= next_req and not muted:
                next_req += db.get_message_by_name("SHIFTER_REQUEST").cycle_time * 1e-3
                if spoil == "repeat":
                    shifter.counter = (shifter.counter - 1) % 16
                elif spoil == "jump":
                    shifter.counter = (shifter.counter + 3) % 16
                data = bytearray(shifter.encode({"GearRequest": lever}))
                if spoil == "corrupt":
                    data[0] ^= 0x01
                elif spoil == "short":
                    data = data[:-1]
                spoil = None
                bus.send(can.Message(arbitration_id=shifter.frame_id, data=bytes(data), is_extended_id=False))
            if now >= next_veh:
                next_veh += db.get_message_by_name("VEHICLE_STATE").cycle_time * 1e-3
                if not silent:
                    bus.send(can.Message(arbitration_id=vehicle.frame_id, data=vehicle.encode(veh), is_extended_id=False))
            frame = bus.recv(timeout=0.002)
            if frame is not None:
                v = status_rx.check(frame.arbitration_id, bytes(frame.data), now)
                if v.ok:
                    key = (int(v.signals["Gear"]), int(v.signals["State"]), int(v.signals["Faults"]))
                    if key != last_status:
                        last_status = key
                        print(f"status: gear {key[0]} state {key[1]} faults {key[2]} position "
                              f"{v.signals['Position']:.3f} mm", flush=True)
    finally:
        bus.shutdown()
    return 0
