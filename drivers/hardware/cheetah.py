"""A thin ctypes binding of the Total Phase Cheetah SPI adapter's C API.

Only the functions the BioTac driver needs. Total Phase ships the API as a
proprietary shared library (``cheetah.so`` / ``cheetah.dll``, from the
"Cheetah Software API" download); it exports each ``ch_*`` function as
``c_ch_*`` plus ``ch_c_version``. graspapp does not ship it: its path comes
from the hardware configuration.

The methods keep the C names and return codes (negative = a ``CH_*`` status)
so that a stand-in of the same API (the tests' ``MockCheetah``) can replace the
library with the same semantics; only buffers are made Pythonic (bytes in,
bytes out). ``check()`` turns a negative status into a ``DeviceFault``.
"""

from __future__ import annotations

import ctypes
import logging
import os
from typing import Protocol

from drivers.errors import DeviceFault, DeviceNotFound

LOG = logging.getLogger(__name__)

# Status codes (negative returns) of the Cheetah API.
CH_OK = 0
CH_UNABLE_TO_LOAD_LIBRARY = -1
CH_UNABLE_TO_LOAD_DRIVER = -2
CH_UNABLE_TO_LOAD_FUNCTION = -3
CH_INCOMPATIBLE_LIBRARY = -4
CH_INCOMPATIBLE_DEVICE = -5
CH_INCOMPATIBLE_DRIVER = -6
CH_COMMUNICATION_ERROR = -7
CH_UNABLE_TO_OPEN = -8
CH_UNABLE_TO_CLOSE = -9
CH_INVALID_HANDLE = -10
CH_CONFIG_ERROR = -11
CH_UNKNOWN_PROTOCOL = -12
CH_STILL_ACTIVE = -13
CH_FUNCTION_NOT_AVAILABLE = -14
CH_OS_ERROR = -15
CH_SPI_WRITE_ERROR = -100
CH_SPI_BATCH_EMPTY_QUEUE = -101
CH_SPI_BATCH_SHORT_BUFFER = -102

STATUS_NAMES: dict[int, str] = {
    value: name for name, value in globals().items() if name.startswith("CH_") and isinstance(value, int)
}

CH_PORT_NOT_FREE = 0x8000
"""Or-ed into a port number by ``ch_find_devices`` when another program holds it."""
CH_TARGET_POWER_OFF = 0x00
CH_TARGET_POWER_ON = 0x01
# ch_spi_configure arguments: SPI mode 0 is polarity "rising/falling" (clock idles
# low, CPOL 0) with phase "sample/setup" (sample on the leading edge, CPHA 0).
CH_SPI_POL_RISING_FALLING = 0
CH_SPI_PHASE_SAMPLE_SETUP = 0
CH_SPI_BITORDER_MSB = 0
SS_ACTIVE_LOW = 0x00
"""``ss_polarity`` bits: 0 = that slave select is active low (the BioTac's)."""

API_VERSION = 0x0306
"""The API version whose semantics this binding implements (v3.06)."""

INSTALL_HINT = (
    "install Total Phase's Cheetah Software API (it provides cheetah.so on Linux) and set "
    "the BioTac section's cheetah library path in the hardware config to that file"
)


def status_name(status: int) -> str:
    """``CH_*`` name of a status code, for error messages."""
    return STATUS_NAMES.get(status, f"status {status}")


def check(status: int, what: str) -> int:
    """Return ``status`` if it is not negative, else raise DeviceFault naming the call."""
    if status < 0:
        raise DeviceFault(f"Cheetah {what} failed: {status_name(status)} ({status})")
    return status


class CheetahApi(Protocol):
    """The part of the Cheetah API the BioTac driver uses (real library or mock)."""

    def ch_find_devices(self, num_devices: int) -> tuple[int, list[int]]:
        """(number of adapters attached, up to ``num_devices`` port numbers, busy ones or-ed 0x8000)."""
        ...

    def ch_open(self, port_number: int) -> int:
        """A handle (> 0) or a negative status."""
        ...

    def ch_close(self, handle: int) -> int: ...

    def ch_spi_configure(self, handle: int, polarity: int, phase: int, bitorder: int, ss_polarity: int) -> int: ...

    def ch_target_power(self, handle: int, power_flag: int) -> int: ...

    def ch_spi_bitrate(self, handle: int, bitrate_khz: int) -> int:
        """Sets the SPI clock; returns the bit rate actually set (kHz)."""
        ...

    def ch_spi_queue_clear(self, handle: int) -> int: ...

    def ch_spi_queue_oe(self, handle: int, oe: int) -> int: ...

    def ch_spi_queue_ss(self, handle: int, active: int) -> int:
        """Queue a slave-select change: bit k set = select line k asserted."""
        ...

    def ch_spi_queue_array(self, handle: int, data_out: bytes) -> int: ...

    def ch_spi_queue_delay_ns(self, handle: int, nanoseconds: int) -> int:
        """Queue a pause; returns the approximate nanoseconds actually queued."""
        ...

    def ch_spi_batch_length(self, handle: int) -> int:
        """Bytes a shift of the current queue returns (one per byte clocked out)."""
        ...

    def ch_spi_batch_shift(self, handle: int, num_bytes: int) -> tuple[int, bytes]:
        """Run the queue once (the queue is kept); (status or byte count, bytes read)."""
        ...


class CheetahLibrary:
    """The real Cheetah shared library, loaded from ``path`` with ctypes.

    Raises DeviceNotFound, saying what to install, when the file is absent or
    is not a compatible Cheetah library.
    """

    def __init__(self, path: str) -> None:
        self.path = path
        if not path or not os.path.isfile(path):
            raise DeviceNotFound(f"Cheetah library not found at {path!r}: {INSTALL_HINT}")
        try:
            self._lib = ctypes.CDLL(path)
        except OSError as exc:
            raise DeviceNotFound(f"Cheetah library {path!r} could not be loaded ({exc}): {INSTALL_HINT}") from exc
        self._bind()
        version = self._lib.ch_c_version()
        software, api_required = version & 0xFFFF, (version >> 16) & 0xFFFF
        if api_required > API_VERSION:
            raise DeviceNotFound(
                f"Cheetah library {path!r} v{software >> 8}.{software & 0xFF:02d} requires API "
                f"v{api_required >> 8}.{api_required & 0xFF:02d}; this binding implements v3.06"
            )
        LOG.info("loaded Cheetah library %s v%d.%02d", path, software >> 8, software & 0xFF)

    def _bind(self) -> None:
        c_int, c_u8, c_u16, c_u32 = ctypes.c_int, ctypes.c_uint8, ctypes.c_uint16, ctypes.c_uint32
        u8p = ctypes.POINTER(c_u8)
        signatures: dict[str, tuple[type, list[type]]] = {
            "ch_c_version": (c_u32, []),
            "c_ch_find_devices": (c_int, [c_int, ctypes.POINTER(c_u16)]),
            "c_ch_open": (c_int, [c_int]),
            "c_ch_close": (c_int, [c_int]),
            "c_ch_spi_configure": (c_int, [c_int, c_int, c_int, c_int, c_u8]),
            "c_ch_target_power": (c_int, [c_int, c_u8]),
            "c_ch_spi_bitrate": (c_int, [c_int, c_int]),
            "c_ch_spi_queue_clear": (c_int, [c_int]),
            "c_ch_spi_queue_oe": (c_int, [c_int, c_u8]),
            "c_ch_spi_queue_ss": (c_int, [c_int, c_u8]),
            "c_ch_spi_queue_array": (c_int, [c_int, c_int, u8p]),
            "c_ch_spi_queue_delay_ns": (c_int, [c_int, c_int]),
            "c_ch_spi_batch_length": (c_int, [c_int]),
            "c_ch_spi_batch_shift": (c_int, [c_int, c_int, u8p]),
        }
        for name, (restype, argtypes) in signatures.items():
            try:
                fn = getattr(self._lib, name)
            except AttributeError as exc:
                raise DeviceNotFound(
                    f"{self.path!r} is not a compatible Cheetah library (no symbol {name}): {INSTALL_HINT}"
                ) from exc
            fn.restype = restype
            fn.argtypes = argtypes

    def ch_find_devices(self, num_devices: int) -> tuple[int, list[int]]:
        ports = (ctypes.c_uint16 * max(num_devices, 1))()
        count = self._lib.c_ch_find_devices(num_devices, ports)
        return count, [int(p) for p in ports[: max(0, min(count, num_devices))]]

    def ch_open(self, port_number: int) -> int:
        return int(self._lib.c_ch_open(port_number))

    def ch_close(self, handle: int) -> int:
        return int(self._lib.c_ch_close(handle))

    def ch_spi_configure(self, handle: int, polarity: int, phase: int, bitorder: int, ss_polarity: int) -> int:
        return int(self._lib.c_ch_spi_configure(handle, polarity, phase, bitorder, ss_polarity))

    def ch_target_power(self, handle: int, power_flag: int) -> int:
        return int(self._lib.c_ch_target_power(handle, power_flag))

    def ch_spi_bitrate(self, handle: int, bitrate_khz: int) -> int:
        return int(self._lib.c_ch_spi_bitrate(handle, bitrate_khz))

    def ch_spi_queue_clear(self, handle: int) -> int:
        return int(self._lib.c_ch_spi_queue_clear(handle))

    def ch_spi_queue_oe(self, handle: int, oe: int) -> int:
        return int(self._lib.c_ch_spi_queue_oe(handle, oe))

    def ch_spi_queue_ss(self, handle: int, active: int) -> int:
        return int(self._lib.c_ch_spi_queue_ss(handle, active))

    def ch_spi_queue_array(self, handle: int, data_out: bytes) -> int:
        buf = (ctypes.c_uint8 * len(data_out)).from_buffer_copy(data_out)
        return int(self._lib.c_ch_spi_queue_array(handle, len(data_out), buf))

    def ch_spi_queue_delay_ns(self, handle: int, nanoseconds: int) -> int:
        return int(self._lib.c_ch_spi_queue_delay_ns(handle, nanoseconds))

    def ch_spi_batch_length(self, handle: int) -> int:
        return int(self._lib.c_ch_spi_batch_length(handle))

    def ch_spi_batch_shift(self, handle: int, num_bytes: int) -> tuple[int, bytes]:
        buf = (ctypes.c_uint8 * max(num_bytes, 1))()
        count = int(self._lib.c_ch_spi_batch_shift(handle, num_bytes, buf))
        return count, bytes(buf[: max(0, min(count, num_bytes))])
