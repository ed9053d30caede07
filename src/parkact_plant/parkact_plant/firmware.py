"""The rig's firmware (``firmware/``, C99) loaded into this process with ctypes: the MCU
emulator runs the MCU's own code, so what the tests exercise is what a board would run."""
from __future__ import annotations

import ctypes
import os
from pathlib import Path

from parkact_common.config import config_dir

ADC_POT, ADC_CURRENT, ADC_SUPPLY = 0, 1, 2

_PWM = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int16)
_BRIDGE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_uint8)
_ADC = ctypes.CFUNCTYPE(ctypes.c_uint16, ctypes.c_void_p, ctypes.c_uint8)
_TIME = ctypes.CFUNCTYPE(ctypes.c_uint32, ctypes.c_void_p)
_WRITE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint8), ctypes.c_size_t)


class _Hal(ctypes.Structure):
    _fields_ = [("pwm_set", _PWM), ("bridge_set", _BRIDGE), ("adc_read", _ADC), ("time_us", _TIME),
                ("uart_write", _WRITE), ("magnet_set", _BRIDGE), ("ctx", ctypes.c_void_p)]


def library_path() -> Path:
    """``$PARKACT_FIRMWARE_LIB``, else ``build/firmware/libparkact_fw.so`` of the source tree."""
    env = os.environ.get("PARKACT_FIRMWARE_LIB")
    return Path(env) if env else config_dir().parent / "build" / "firmware" / "libparkact_fw.so"


def load_library() -> ctypes.CDLL:
    path = library_path()
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: build the firmware with tools/setup.sh "
                                "(cmake -S firmware -B build/firmware && cmake --build build/firmware)")
    lib = ctypes.CDLL(str(path))
    vp, u8p, sz = ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint8), ctypes.c_size_t
    for name, res, args in (
            ("pa_mcu_size", sz, []), ("pa_mcu_init", None, [vp, ctypes.POINTER(_Hal), ctypes.c_uint32,
                                                            ctypes.c_uint32, ctypes.c_uint8]),
            ("pa_mcu_rx", None, [vp, u8p, sz]), ("pa_mcu_tick", None, [vp]),
            ("pa_mcu_configured", ctypes.c_int, [vp]), ("pa_mcu_period_us", ctypes.c_uint32, [vp]),
            ("pa_mcu_bridge", ctypes.c_uint8, [vp]), ("pa_mcu_duty", ctypes.c_int16, [vp]),
            ("pa_mcu_watchdog_tripped", ctypes.c_int, [vp]), ("pa_mcu_faults", ctypes.c_uint16, [vp]),
            ("pa_mcu_latch_released", ctypes.c_int, [vp]),
            ("pa_mcu_frames_bad", ctypes.c_uint32, [vp]),
            ("pa_frame_encode", sz, [u8p, sz, u8p]), ("pa_frame_decode", sz, [u8p, sz, u8p]),
            ("pa_crc16", ctypes.c_uint16, [u8p, sz])):
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res, args
    return lib


def _buf(data: bytes):
    return (ctypes.c_uint8 * max(1, len(data))).from_buffer_copy(data or b"\0")


class Firmware:
    """One MCU running the firmware, behind a HAL of Python callables.

    ``adc`` returns the raw counts of a channel; ``time_us`` the MCU's free-running
    microseconds; what the MCU sends goes to ``write(bytes)``. The outputs (``bridge``,
    ``duty_q15``) are read back from the firmware after each call.
    """

    def __init__(self, adc, time_us, write, board_id: int = 0x5041524B, build: int = 1, adc_bits: int = 12):
        self.lib = load_library()
        self._mcu = ctypes.create_string_buffer(self.lib.pa_mcu_size())
        self._adc, self._time_us, self._write = adc, time_us, write
        # the callbacks must outlive the firmware's pointers to them
        self._hal = _Hal(_PWM(lambda ctx, duty: None), _BRIDGE(lambda ctx, state: None),
                         _ADC(lambda ctx, ch: self._adc(ch)), _TIME(lambda ctx: self._time_us() & 0xFFFFFFFF),
                         _WRITE(lambda ctx, data, n: self._write(ctypes.string_at(data, n))),
                         _BRIDGE(lambda ctx, powered: None), None)
        self.board_id, self.build, self.adc_bits = board_id, build, adc_bits
        self.reset()

    def reset(self) -> None:
        """Power-on (or a reset): bridge open, unconfigured, a HELLO_ACK sent unasked."""
        self.lib.pa_mcu_init(self._mcu, ctypes.byref(self._hal), self.board_id, self.build, self.adc_bits)

    def rx(self, data: bytes) -> None:
        if data:
            self.lib.pa_mcu_rx(self._mcu, _buf(data), len(data))

    def tick(self) -> None:
        self.lib.pa_mcu_tick(self._mcu)

    @property
    def configured(self) -> bool:
        return bool(self.lib.pa_mcu_configured(self._mcu))

    @property
    def period_us(self) -> int:
        return self.lib.pa_mcu_period_us(self._mcu)

    @property
    def bridge(self) -> int:
        return self.lib.pa_mcu_bridge(self._mcu)

    @property
    def duty_q15(self) -> int:
        return self.lib.pa_mcu_duty(self._mcu)

    @property
    def watchdog_tripped(self) -> bool:
        return bool(self.lib.pa_mcu_watchdog_tripped(self._mcu))

    @property
    def latch_released(self) -> bool:
        """The holding magnet's supply cut by a command (the latch lets go)."""
        return bool(self.lib.pa_mcu_latch_released(self._mcu))

    @property
    def faults(self) -> int:
        return self.lib.pa_mcu_faults(self._mcu)

    @property
    def frames_bad(self) -> int:
        return self.lib.pa_mcu_frames_bad(self._mcu)


def c_frame_encode(lib, payload: bytes) -> bytes:
    """The C library's framing of ``payload`` (for the byte-for-byte checks)."""
    out = (ctypes.c_uint8 * 64)()
    n = lib.pa_frame_encode(_buf(payload), len(payload), out)
    return bytes(out[:n])


def c_frame_decode(lib, body: bytes) -> bytes | None:
    out = (ctypes.c_uint8 * 64)()
    n = lib.pa_frame_decode(_buf(body), len(body), out)
    return bytes(out[:n]) if n else None
