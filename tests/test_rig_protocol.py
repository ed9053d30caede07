"""The rig protocol without ROS: the shared vectors on both sides (Python here, the C library
through ctypes and its own unit tests), frames under corruption and garbage, and the handshake
with the MCU emulator over a pseudo-terminal."""
import os
import signal
import subprocess
import sys
import time

import crc
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from parkact_common.config import config_dir
from parkact_plant import rig_protocol as proto
from parkact_plant.firmware import c_frame_decode, c_frame_encode, library_path, load_library
from parkact_plant.rig_link import McuClock, RigError, RigLink, parse_rig_params
from parkact_common.params_io import load_params
from ros_util import require_real_time

VECTORS = config_dir().parent / "firmware" / "test" / "vectors.txt"


def vectors():
    for line in VECTORS.read_text().splitlines():
        if line and not line.startswith("#"):
            name, payload, frame = line.split()
            yield name, bytes.fromhex(payload), bytes.fromhex(frame)


def test_the_firmware_unit_tests_pass():
    """The C library's own tests (cmake/ctest's test_fw), over the same vectors file."""
    exe = library_path().parent / "test_fw"
    out = subprocess.run([str(exe), str(VECTORS)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"vectors: {len(proto.vector_messages())} checked" in out.stdout


def test_python_writes_and_reads_the_shared_vectors():
    messages = dict(proto.vector_messages())
    names = []
    for name, payload, frame in vectors():
        names.append(name)
        msg = messages[name]
        assert proto.pack(msg) == payload and proto.encode(msg) == frame, name
        assert proto.unpack(proto.decode_frame(frame[:-1])) == msg
    assert names == [n for n, _ in proto.vector_messages()]


def test_the_stdlib_crc_is_the_catalogued_ccitt_false():
    ref = crc.Calculator(crc.Crc16.IBM_3740)            # CRC-16/CCITT-FALSE in the crc catalogue
    for data in (b"123456789", b"", b"\x00" * 7, bytes(range(256))):
        assert proto.crc16(data) == ref.checksum(data)
    assert proto.crc16(b"123456789") == 0x29B1


@settings(max_examples=300, deadline=None)
@given(st.binary(min_size=1, max_size=proto.MAX_PAYLOAD))
def test_python_and_c_frame_byte_for_byte(payload):
    lib = load_library()
    frame = proto.encode_frame(payload)
    assert c_frame_encode(lib, payload) == frame
    assert c_frame_decode(lib, frame[:-1]) == payload == proto.decode_frame(frame[:-1])


def test_every_single_bit_flip_of_every_vector_is_refused_on_both_sides():
    lib = load_library()
    n = 0
    for _, payload, frame in vectors():
        body = frame[:-1]
        for i in range(len(body)):
            for bit in range(8):
                bad = bytearray(body)
                bad[i] ^= 1 << bit
                if 0 in bad:
                    continue                       # a new delimiter: two short frames, both refused below
                with pytest.raises(proto.FrameError):
                    proto.decode_frame(bytes(bad))
                assert c_frame_decode(lib, bytes(bad)) is None
                n += 1
    assert n > 1000


def test_garbage_between_frames_costs_only_the_frames_it_hits():
    import random
    rng = random.Random(3)
    good = [proto.Sample(k, k * 1000, k, 2048, 2457, 1, 0, 0, k, 100) for k in range(50)]
    stream = b""
    for k, msg in enumerate(good):
        stream += proto.encode(msg)
        if k % 10 == 5:
            stream += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
    reader = proto.FrameReader()
    got = []
    for i in range(0, len(stream), 7):                # as a UART hands it over: in pieces
        got += reader.feed(stream[i:i + 7])
    # a burst may take the frame after it (its delimiter is eaten): at most one per burst
    assert len(got) >= len(good) - 5 and all(m in good for m in got)
    assert reader.bad_frames >= 1


def test_input_discarded_mid_frame_resyncs_without_a_bad_frame():
    """The rig node discards what the port held at activation: the bytes left of the frame it
    cut are skipped to the next delimiter, not counted as a CRC error; the next frame is read."""
    a, b = (proto.Sample(k, k * 1000, k, 2048, 2457, 1, 0, 0, k, 100) for k in (1, 2))
    frame_a, frame_b = proto.encode(a), proto.encode(b)
    reader = proto.FrameReader()
    assert reader.feed(frame_a[:5]) == []
    reader.resync()                                   # the port's buffer dropped here
    assert reader.feed(frame_a[9:] + frame_b) == [b]
    assert reader.bad_frames == 0 and reader.frames == 1
    # without the resync the cut frame is an error, as a corrupted one on the wire is
    reader = proto.FrameReader()
    reader.feed(frame_a[:5])
    assert reader.feed(frame_a[9:] + frame_b) == [b] and reader.bad_frames == 1


def test_unknown_type_and_wrong_length_are_errors():
    with pytest.raises(proto.FrameError, match="unknown message type"):
        proto.unpack(b"\x7f\x00")
    with pytest.raises(proto.FrameError, match="expected"):
        proto.unpack(proto.pack(proto.Hello()) + b"\x00")


def _session_after_a_backlog(clock: McuClock, start_from: bool, wrap_at: int = 0):
    """A session whose first read brings 100 samples (1 ms apart, the oldest made 100 ms before
    the read), then 500 samples each read 0.2 ms after it was made. Returns (stamps, arrivals)."""
    t0_s, backlog = 50.0, 100
    mcu_us = [(wrap_at + 1000 * k) & 0xFFFFFFFF for k in range(backlog + 500)]
    made_s = [t0_s + 1e-3 * k for k in range(backlog + 500)]
    arrivals = [made_s[backlog - 1] + 2e-4] * backlog + [t + 2e-4 for t in made_s[backlog:]]
    if start_from:
        clock.start_from(mcu_us[backlog - 1], arrivals[0])
    return [clock.stamp_s(u, a) for u, a in zip(mcu_us, arrivals)], arrivals


@pytest.mark.parametrize("wrap_at", [0, 0xFFFFFFFF - 50_000], ids=["plain", "wrapping_in_the_backlog"])
def test_a_session_starting_with_a_backlog_keeps_the_mcus_spacing(wrap_at):
    stamps, arrivals = _session_after_a_backlog(McuClock(), True, wrap_at)
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert min(gaps) > 0.95e-3 and max(gaps) < 1.05e-3, (min(gaps), max(gaps))
    assert all(s <= a + 1e-9 for s, a in zip(stamps, arrivals))      # never after its arrival
    assert abs(arrivals[-1] - stamps[-1]) < 1e-5      # on the least delay seen, found at once


def test_a_session_stamped_from_its_oldest_sample_runs_slow_for_a_while():
    """What ``start_from`` is for: the oldest sample's 100 ms delay taken as the offset comes
    down at 30 % of the MCU's spacing, 333 ms of samples stamped 0.7 ms apart."""
    stamps, arrivals = _session_after_a_backlog(McuClock(), False)
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert sum(g < 0.75e-3 for g in gaps) > 300, min(gaps)


def test_the_link_budget_fits_half_the_default_baud_rate():
    """docs/rig-protocol.md: 1 kHz of SAMPLE frames in at most half the UART at the default baud."""
    p = parse_rig_params(load_params([config_dir() / "rig.yaml"], "rig", {"control_period_s": 1e-3}))
    bits_per_s = proto.FRAME_BYTES[proto.SAMPLE] * 10 * 1000          # 8N1: 10 bits a byte
    assert bits_per_s <= 0.5 * p.baud, (bits_per_s, p.baud)


@pytest.fixture()
def emulator(tmp_path):
    procs = []

    def start(*args):
        link = tmp_path / f"link{len(procs)}"
        p = subprocess.Popen([sys.executable, "-m", "parkact_plant.mcu_emulator", "--pty", str(link), *args],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             start_new_session=True)
        procs.append(p)
        deadline = time.monotonic() + 30
        while not link.exists():
            assert p.poll() is None and time.monotonic() < deadline, p.stdout.read()
            time.sleep(0.05)
        return p, link
    yield start
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
        p.wait(10)


def _config():
    return proto.Config(1000, 20, 100, 10000, 32112)


def test_handshake_and_samples_from_the_emulator(emulator):
    p, link = emulator()
    rl = RigLink(str(link), 921600)
    rl.open()
    hello = rl.handshake(_config(), 2.0)
    assert hello.version == proto.PROTOCOL_VERSION and hello.adc_bits == 12
    samples = []
    deadline = time.monotonic() + 2.0
    while len(samples) < 200 and time.monotonic() < deadline:
        samples += [m for m in rl.read() if isinstance(m, proto.Sample)]
    assert len(samples) >= 200
    seqs = [s.seq for s in samples]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))          # none lost
    dts = {(b.mcu_time_us - a.mcu_time_us) for a, b in zip(samples, samples[1:])}
    assert all(dt > 0 and dt % 1000 == 0 for dt in dts), dts
    if dts != {1000}:
        # an emulator descheduled past its catch-up limit skips periods, its clock jumping by
        # them: the machine's, where the loop without ROS misses its own periods right now
        require_real_time()
    assert dts == {1000}                                              # the MCU's timer: a period apart
    assert all(s.bridge_state == proto.BRIDGE_OPEN for s in samples)  # no command yet: nothing drives
    rl.close()


def test_a_firmware_of_another_version_is_refused_naming_both(emulator):
    other = proto.PROTOCOL_VERSION + 1
    p, link = emulator("--report-version", str(other))
    rl = RigLink(str(link), 921600)
    rl.open()
    with pytest.raises(RigError, match=f"version {other}, this host version {proto.PROTOCOL_VERSION}"):
        rl.handshake(_config(), 2.0)
    rl.close()


def test_a_missing_port_is_a_clear_error(tmp_path):
    with pytest.raises(RigError, match="cannot open"):
        RigLink(str(tmp_path / "nothing"), 921600).open()


def test_a_command_read_late_is_applied_at_a_tick_after_it_not_at_one_caught_up_on(tmp_path):
    """Descheduled, the emulator catches up on ticks stamped with their own past times; a
    command that came during the stall must not be applied at one of them (the rig node would
    see it applied before it was sent: a negative round trip)."""
    import io
    from parkact_plant.mcu_emulator import McuEmulator, WireFaults
    from parkact_plant.params import load_plant_params
    from parkact_plant.plant import Plant

    emu = McuEmulator(tmp_path / "link", Plant(load_plant_params()), WireFaults(), 1e-3, 921600, out=io.StringIO())
    emu.plug()
    rl = RigLink(str(tmp_path / "link"), 921600)
    rl.open()
    try:
        def exchange(kind, deadline_s=None):
            for _ in range(50):
                emu.step(1e-3, deadline_s)
                got = [m for m in rl.read() if isinstance(m, kind)]
                if got:
                    return got
            raise AssertionError(f"no {kind.__name__}")

        rl.send(proto.Hello(proto.PROTOCOL_VERSION))
        exchange(proto.HelloAck)
        rl.send(_config())
        exchange(proto.ConfigAck)
        sent_s = time.perf_counter()
        seq = rl.command(True, 0.1, 0)
        time.sleep(0.01)                                   # the command waits in the pty
        emu.poll()                                         # and is read now, after the ticks below
        for k in range(5):                                 # catching up on ticks before it was sent
            late = exchange(proto.Sample, sent_s - (5 - k) * 1e-3)
            assert all(s.last_command_seq != seq for s in late), late
        applied = []
        for _ in range(5):
            applied += [s for s in exchange(proto.Sample, time.perf_counter()) if s.last_command_seq == seq]
        assert applied, "the command was never applied"
        assert applied[0].mcu_time_us * 1e-6 + emu.t0 >= sent_s
    finally:
        rl.close()
        emu.close()


def test_a_release_command_cuts_the_magnet_and_the_samples_say_so(emulator):
    """COMMAND.enable bit 1 (``MotorCommand.release_latch`` through the rig node): the MCU's
    firmware opens the magnet's switch, the bridge stays open, and every SAMPLE flags it until a
    command without the bit."""
    p, link = emulator()
    rl = RigLink(str(link), 921600)
    rl.open()
    rl.handshake(_config(), 2.0)

    def answers(enable, release_latch, n=20):
        """Samples that answer this command, sent again at every read as the rig node sends one
        each period: until ``n`` of them came with the watchdog quiet. (Sent once, a stall of the
        emulator or of this test longer than _config's 20 ms watchdog trips it: the bridge brakes,
        as it must, and the samples say so; a loaded fresh clone did that.)"""
        sent, got, deadline = set(), [], time.monotonic() + 5.0
        while sum(not s.watchdog_tripped for s in got) < n and time.monotonic() < deadline:
            sent.add(rl.command(enable, 0.0, 0, release_latch=release_latch))
            got += [m for m in rl.read() if isinstance(m, proto.Sample) and m.last_command_seq in sent]
        assert sum(not s.watchdog_tripped for s in got) >= n, got
        return got

    released = answers(False, True)
    assert all(s.latch_released for s in released)                  # cut through a trip too
    assert all(s.bridge_state == proto.BRIDGE_OPEN for s in released if not s.watchdog_tripped)
    assert not any(s.latch_released for s in answers(True, False))
    rl.close()
