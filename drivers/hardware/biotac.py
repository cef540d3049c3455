"""BioTac SP fingertips on a Total Phase Cheetah SPI adapter (up to three per adapter).

One batch of the Cheetah's queue is one 54-sample frame for every BioTac on
the bus: per sample, the command byte goes to all of them at once (all
selects asserted), then after at least 50 µs each BioTac's 2-byte reply is
read in turn with only its select asserted; a trailing pause paces samples
at ``sample_rate_hz`` (4.4 kHz). The queue is built once and shifted again
and again by a reader thread (the Cheetah keeps its queue after a shift).

Bad words never raise: a parity failure or an ``A5 xx`` error reply is
counted and the slot keeps its previous good value. Frames are published
only once every slot has had a good value, so a frame never carries a
made-up number. Too many bad words (a loose or unplugged BioTac reads
``FF FF``), the adapter vanishing, or the reader dying show up in
``fault()``.
"""

from __future__ import annotations

import collections
import logging
import threading
from collections.abc import Mapping

import numpy as np

from drivers.base import BIOTAC_FRAME_CHANNELS, FINGERS, Fingertip, FingertipFrame, QueuedFingertip
from drivers.clock import Clock
from drivers.errors import DeviceFault, DeviceNotFound, DriverError
from drivers.fingertips.biotac_sp import BIOTAC_SP
from drivers.hardware import cheetah as ch
from drivers.hardware.biotac_protocol import WordStatus, decode_words, frame_commands

LOG = logging.getLogger(__name__)

VALID_SELECTS = (0x01, 0x02, 0x04)
READ_DELAY_NS = 50_000
"""Minimum pause between a command and reading its reply (SynTouch: ≥ 50 µs)."""
FAULT_WINDOW_FRAMES = 50
"""Frames over which the bad-word fraction is judged (≈ 0.6 s at 81.5 frames/s)."""
MAX_BAD_WORD_FRACTION = 0.1
MAX_FAILED_SHIFTS = 3
"""Consecutive failed batch shifts after which the adapter counts as gone."""


def decode_batch(data: bytes, n_tips: int) -> tuple[np.ndarray, np.ndarray]:
    """Split one shift's bytes into per-tip words and decode them all at once.

    Per sample the shift returns 2 bytes clocked during the command (ignored),
    then 2 reply bytes per BioTac in select order. Returns (values, status),
    each (54, n_tips).
    """
    samples = np.frombuffer(data, dtype=np.uint8).reshape(len(BIOTAC_FRAME_CHANNELS), 2 + 2 * n_tips)
    return decode_words(samples[:, 2::2], samples[:, 3::2])


class BioTacFingertip(QueuedFingertip):
    """One BioTac SP on the shared Cheetah bus; frames are raw counts in ``BIOTAC_FRAME_CHANNELS`` order."""

    kind = BIOTAC_SP.name

    def __init__(self, bus: _CheetahBioTacBus, finger: str, select: int, queue_frames: int) -> None:
        super().__init__(queue_frames)
        self.finger = finger
        self.select = select
        self._bus = bus
        n = len(BIOTAC_FRAME_CHANNELS)
        self._last = np.zeros(n, dtype=np.uint16)
        self._seen = np.zeros(n, dtype=bool)
        self._bad_window: collections.deque[int] = collections.deque(maxlen=FAULT_WINDOW_FRAMES)
        self._fault: str | None = None
        self._closed = False
        self.frames_received = 0
        self.parity_errors = 0
        self.error_replies = 0

    # Called on the reader thread only.
    def _ingest(self, values: np.ndarray, status: np.ndarray, device_time_s: float, receive_time_s: float) -> None:
        ok = status == WordStatus.OK
        n_parity = int(np.count_nonzero(status == WordStatus.PARITY))
        n_error = int(np.count_nonzero(status == WordStatus.ERROR_REPLY))
        self.parity_errors += n_parity
        self.error_replies += n_error
        self._last[ok] = values[ok]
        self._seen |= ok
        self._bad_window.append(n_parity + n_error)
        if self._fault is None and len(self._bad_window) == FAULT_WINDOW_FRAMES:
            fraction = sum(self._bad_window) / (FAULT_WINDOW_FRAMES * len(values))
            if fraction > MAX_BAD_WORD_FRACTION:
                self._fault = (
                    f"BioTac {self.finger} (select 0x{self.select:02X}): {fraction:.0%} of words failed "
                    f"parity or were error replies over the last {FAULT_WINDOW_FRAMES} frames "
                    "(sensor unplugged or cable noise?)"
                )
                LOG.error(self._fault)
        if not self._seen.all():
            return
        frame = FingertipFrame(
            finger=self.finger,
            kind=BIOTAC_SP.name,
            values=self._last.copy(),
            device_time_s=device_time_s,
            receive_time_s=receive_time_s,
        )
        self._queue(frame)
        self.frames_received += 1

    def fault(self) -> str | None:
        return self._bus.fault() or self._fault

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._bus.release()


class _CheetahBioTacBus:
    """The adapter, its queued frame batch and the reader thread shared by the BioTacs on it."""

    def __init__(
        self,
        api: ch.CheetahApi,
        handle: int,
        port: int,
        clock: Clock,
        bitrate_khz: int,
        sample_rate_hz: float,
    ) -> None:
        self._api = api
        self._handle = handle
        self.port = port
        self._clock = clock
        self._bitrate_khz = bitrate_khz
        self._sample_rate_hz = sample_rate_hz
        self.tips: list[BioTacFingertip] = []
        self._fault: str | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._users = 0
        self._lock = threading.Lock()
        self.batch_length = 0
        self.batch_duration_s = 0.0

    def build_queue(self) -> None:
        """Queue one 54-sample frame for every attached BioTac (raises DeviceFault on a refused call)."""
        api, h = self._api, self._handle
        selects = [t.select for t in self.tips]
        all_selects = 0
        for s in selects:
            all_selects |= s
        ns_per_byte = 8e6 / self._bitrate_khz
        period_ns = 1e9 / self._sample_rate_hz
        ch.check(api.ch_spi_queue_clear(h), "ch_spi_queue_clear")
        ch.check(api.ch_spi_queue_oe(h, 1), "ch_spi_queue_oe")
        total_ns = 0.0
        for cmd in frame_commands():
            ch.check(api.ch_spi_queue_ss(h, all_selects), "ch_spi_queue_ss")
            ch.check(api.ch_spi_queue_array(h, bytes((cmd, 0x00))), "ch_spi_queue_array")
            ch.check(api.ch_spi_queue_ss(h, 0), "ch_spi_queue_ss")
            queued = ch.check(api.ch_spi_queue_delay_ns(h, READ_DELAY_NS), "ch_spi_queue_delay_ns")
            if queued < READ_DELAY_NS:
                # The adapter rounds delays to its clock; never read early.
                queued += ch.check(api.ch_spi_queue_delay_ns(h, READ_DELAY_NS - queued), "ch_spi_queue_delay_ns")
            for s in selects:
                ch.check(api.ch_spi_queue_ss(h, s), "ch_spi_queue_ss")
                ch.check(api.ch_spi_queue_array(h, b"\x00\x00"), "ch_spi_queue_array")
                ch.check(api.ch_spi_queue_ss(h, 0), "ch_spi_queue_ss")
            wire_ns = (2 + 2 * len(selects)) * ns_per_byte
            tail_ns = int(period_ns - wire_ns - queued)
            if tail_ns > 0:
                tail_ns = ch.check(api.ch_spi_queue_delay_ns(h, tail_ns), "ch_spi_queue_delay_ns")
            total_ns += wire_ns + queued + max(tail_ns, 0)
        self.batch_length = ch.check(api.ch_spi_batch_length(h), "ch_spi_batch_length")
        expected = len(BIOTAC_FRAME_CHANNELS) * (2 + 2 * len(selects))
        if self.batch_length != expected:
            raise DeviceFault(f"Cheetah on port {self.port}: batch is {self.batch_length} bytes, expected {expected}")
        self.batch_duration_s = total_ns * 1e-9

    def start(self) -> None:
        self._users = len(self.tips)
        self._thread = threading.Thread(target=self._run, name=f"biotac-cheetah-{self.port}", daemon=True)
        self._thread.start()

    def fault(self) -> str | None:
        if self._fault is None and self._thread is not None and not self._thread.is_alive() and not self._stop.is_set():
            self._fault = f"BioTac reader for Cheetah port {self.port} stopped unexpectedly"
        return self._fault

    def _run(self) -> None:
        n_tips = len(self.tips)
        failures = 0
        try:
            while not self._stop.is_set():
                t0 = self._clock.now()
                count, data = self._api.ch_spi_batch_shift(self._handle, self.batch_length)
                short = count >= 0 and (count != self.batch_length or len(data) != self.batch_length)
                if count < 0 or short:
                    failures += 1
                    if failures >= MAX_FAILED_SHIFTS:
                        what = f"{count} of {self.batch_length} bytes" if short else ch.status_name(count)
                        self._fault = (
                            f"Cheetah adapter on port {self.port} stopped answering: "
                            f"{what} on {failures} batch shifts in a row (unplugged?)"
                        )
                        LOG.error(self._fault)
                        return
                    self._stop.wait(0.01)
                    continue
                failures = 0
                receive_t = self._clock.now()
                values, status = decode_batch(data, n_tips)
                device_t = t0 + self.batch_duration_s
                for k, tip in enumerate(self.tips):
                    tip._ingest(values[:, k], status[:, k], device_t, receive_t)
        except Exception as exc:  # the reader must report, never vanish silently
            self._fault = f"BioTac reader for Cheetah port {self.port} died: {exc!r}"
            LOG.exception("BioTac reader died")

    def release(self) -> None:
        """One fingertip is done; the last one stops the reader and closes the adapter."""
        with self._lock:
            self._users -= 1
            if self._users > 0:
                return
        self.shutdown()

    def shutdown(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for call in (
            lambda: self._api.ch_spi_queue_clear(self._handle),
            lambda: self._api.ch_target_power(self._handle, ch.CH_TARGET_POWER_OFF),
            lambda: self._api.ch_close(self._handle),
        ):
            try:
                call()
            except Exception:  # closing must go on: the adapter may already be gone
                LOG.debug("Cheetah close step failed", exc_info=True)


def _validate_selects(selects: Mapping[str, int]) -> list[tuple[str, int]]:
    if not selects:
        raise DriverError("BioTac selects: at least one finger must be given (e.g. {thumb: 1})")
    seen: set[int] = set()
    out = []
    for finger, sel in selects.items():
        if finger not in FINGERS:
            raise DriverError(f"BioTac selects: unknown finger {finger!r}; allowed: {', '.join(FINGERS)}")
        if sel not in VALID_SELECTS:
            raise DriverError(f"BioTac selects: {finger} has select {sel!r}; allowed: 0x01, 0x02, 0x04")
        if sel in seen:
            raise DriverError(f"BioTac selects: select 0x{sel:02X} is used twice")
        seen.add(sel)
        out.append((finger, sel))
    return sorted(out, key=lambda fs: fs[1])


def _pick_port(api: ch.CheetahApi, port: int | None) -> int:
    count, ports = api.ch_find_devices(16)
    if count <= 0:
        raise DeviceNotFound("no Cheetah SPI adapter found on USB (ch_find_devices found none)")
    if port is None:
        free = [p for p in ports if not p & ch.CH_PORT_NOT_FREE]
        if not free:
            raise DeviceNotFound(f"every Cheetah adapter is in use by another program (ports {ports})")
        return free[0]
    for p in ports:
        if p & ~ch.CH_PORT_NOT_FREE == port:
            if p & ch.CH_PORT_NOT_FREE:
                raise DeviceNotFound(f"Cheetah adapter on port {port} is in use by another program")
            return port
    raise DeviceNotFound(f"no Cheetah adapter on port {port} (found ports {[p & 0x7FFF for p in ports]})")


def open_biotacs(
    library_path: str,
    selects: dict[str, int],
    clock: Clock,
    bitrate_khz: int = 4400,
    *,
    api: ch.CheetahApi | None = None,
    port: int | None = None,
    sample_rate_hz: float = 4400.0,
    queue_frames: int = 1024,
) -> dict[str, Fingertip]:
    """Open the Cheetah adapter and start reading the BioTacs on ``selects`` ({finger: 0x01|0x02|0x04}).

    ``library_path`` is the Cheetah shared library; ``api`` replaces it (tests pass a
    ``MockCheetah``). ``port`` picks an adapter (default: the first free one).
    ``bitrate_khz`` is the SPI clock; ``sample_rate_hz`` the per-BioTac sample
    rate (4400: 81.5 frames/s). Returns one Fingertip per finger, in ``FINGERS`` order.
    Raises DeviceNotFound (library, adapter) or DriverError (bad selects).
    """
    order = _validate_selects(selects)
    if bitrate_khz <= 0 or sample_rate_hz <= 0:
        raise DriverError(f"BioTac: bitrate {bitrate_khz} kHz and sample rate {sample_rate_hz} Hz must be > 0")
    lib: ch.CheetahApi = api if api is not None else ch.CheetahLibrary(library_path)
    chosen = _pick_port(lib, port)
    handle = lib.ch_open(chosen)
    if handle <= 0:
        raise DeviceNotFound(f"Cheetah adapter on port {chosen} could not be opened: {ch.status_name(handle)}")
    try:
        ch.check(
            lib.ch_spi_configure(
                handle,
                ch.CH_SPI_POL_RISING_FALLING,
                ch.CH_SPI_PHASE_SAMPLE_SETUP,
                ch.CH_SPI_BITORDER_MSB,
                ch.SS_ACTIVE_LOW,
            ),
            "ch_spi_configure",
        )
        # The BioTac interface board is powered from the adapter's target-power pins.
        ch.check(lib.ch_target_power(handle, ch.CH_TARGET_POWER_ON), "ch_target_power")
        actual_khz = ch.check(lib.ch_spi_bitrate(handle, bitrate_khz), "ch_spi_bitrate")
        if actual_khz != bitrate_khz:
            LOG.info("Cheetah port %d: asked for %d kHz, running at %d kHz", chosen, bitrate_khz, actual_khz)
        bus = _CheetahBioTacBus(lib, handle, chosen, clock, actual_khz, sample_rate_hz)
        bus.tips = [BioTacFingertip(bus, finger, sel, queue_frames) for finger, sel in order]
        bus.build_queue()
    except DriverError:
        lib.ch_close(handle)
        raise
    bus.start()
    by_finger = {t.finger: t for t in bus.tips}
    return {f: by_finger[f] for f in FINGERS if f in by_finger}
