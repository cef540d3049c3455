"""A stand-in for the Cheetah library with up to three BioTac SPs on its SPI bus.

``MockCheetah`` has the methods and return conventions of
``drivers.hardware.cheetah.CheetahLibrary``, so the BioTac driver runs
against it unchanged. Each shift of the queued batch is simulated byte by
byte as the bus would see it:

- a transfer whose first byte has the top bit set is a sampling command to
  every selected BioTac; with more than one selected, MISO carries nothing
  useful (0xFF);
- a 2-byte transfer with a single BioTac selected reads its reply to the
  last command: the parity-encoded word of the scripted signal, ``A5 3F``
  for an unknown channel, ``A5 45`` for a command with bad parity;
- a read less than 50 µs after the command is a timing violation (the reply
  comes back as ``00 00``, which fails parity), counted;
- an absent BioTac reads ``FF FF`` (pull-ups), which fails parity.

Everything the driver sent is recorded (command bytes, a histogram of every
MOSI byte) so tests can check the command schedule and that 0xA1 never went
out. Errors can be injected at seeded random rates; each injection is
counted per select so tests compare the driver's counts to the truth.
With ``realtime`` a shift sleeps for the batch's duration on the wire, as
the real adapter blocks, which also keeps the reader thread from spinning.
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from drivers.hardware import cheetah as ch
from drivers.hardware.biotac_protocol import (
    CHANNEL_OF_NAME,
    ERROR_CODE_PARITY,
    ERROR_CODE_UNKNOWN_COMMAND,
    ERROR_REPLY_PREFIX,
    ODD_PARITY_OK,
    PAC,
    PDC,
    STREAMING_COMMAND,
    TAC,
    TDC,
    encode_word,
)

Signal = Callable[[int, int, int], int]
"""signal(select, channel, sample_index) -> 12-bit count; sample_index counts that BioTac's samples."""

MIN_READ_DELAY_NS = 50_000
VALID_CHANNELS = frozenset(CHANNEL_OF_NAME.values())


def resting_signal(select: int, channel: int, sample_index: int) -> int:
    """A plausible untouched BioTac: electrodes 2300..3200 counts, PAC a small tone, PDC/TDC steady.

    Deterministic, distinct per select and channel, and varying with time so
    that a stale or reordered value shows up in tests.
    """
    if channel == PAC:
        return 2048 + int(40 * np.sin(2 * np.pi * sample_index / 37.0)) + select
    if channel == PDC:
        return 1900 + 10 * select + (sample_index // 54) % 7
    if channel in (TAC, TDC):
        return 2200 + 5 * channel + select
    return 2300 + 30 * (channel - 17) + 20 * select + (sample_index // 54) % 11


@dataclass
class _BioTacState:
    pending: int | None = None
    """Value due at the next read (-1 = a corrupted or error reply), None when nothing was asked."""
    pending_reply: bytes = b""
    """The reply bytes due at the next read, computed when the command arrived."""
    delay_since_command_ns: int = 0
    samples: int = 0
    batch_values: list[int | None] = field(default_factory=list)


class MockCheetah:
    """One emulated Cheetah adapter (port 0 by default) with BioTacs on the given selects."""

    def __init__(
        self,
        signal: Signal = resting_signal,
        *,
        selects_present: tuple[int, ...] = (0x01, 0x02, 0x04),
        ports: tuple[int, ...] = (0,),
        busy_ports: tuple[int, ...] = (),
        realtime: bool = True,
        parity_error_rate: float = 0.0,
        error_reply_rate: float = 0.0,
        seed: int = 0,
        history: int = 4096,
    ) -> None:
        self._signal = signal
        self._present = set(selects_present)
        self._ports = ports
        self._busy = set(busy_ports)
        self.realtime = realtime
        self._rng = np.random.default_rng(seed)
        self._lock = threading.Lock()
        self.parity_error_rate = parity_error_rate
        self.error_reply_rate = error_reply_rate
        self._handles: dict[int, int] = {}
        self._queue: list[tuple[str, object]] = []
        self._disconnected = False
        self._state = {s: _BioTacState() for s in (0x01, 0x02, 0x04)}
        # What the driver did, for tests.
        self.configured: tuple[int, int, int, int] | None = None
        self.bitrate_khz: int | None = None
        self.target_power_calls: list[int] = []
        self.shifts = 0
        self.commands_sent: collections.deque[int] = collections.deque(maxlen=1_000_000)
        self.mosi_histogram = np.zeros(256, dtype=np.int64)
        self.timing_violations = 0
        self.streaming_commands = 0
        self.injected_parity = collections.Counter[int]()
        self.injected_error_replies = collections.Counter[int]()
        self.returned_frames: dict[int, collections.deque[list[int | None]]] = {
            s: collections.deque(maxlen=history) for s in (0x01, 0x02, 0x04)
        }
        """Per select, per shift: the values returned by each read (None where corrupted)."""

    # -- test controls -------------------------------------------------------------------------
    def disconnect(self) -> None:
        """Pull the adapter's USB cable: every later call fails with CH_COMMUNICATION_ERROR."""
        self._disconnected = True

    # -- Cheetah API -----------------------------------------------------------------------------
    def _valid(self, handle: int) -> int:
        if self._disconnected:
            return ch.CH_COMMUNICATION_ERROR
        return ch.CH_OK if handle in self._handles else ch.CH_INVALID_HANDLE

    def ch_find_devices(self, num_devices: int) -> tuple[int, list[int]]:
        if self._disconnected:
            return 0, []
        ports = [
            p | (ch.CH_PORT_NOT_FREE if p in self._busy or p in self._handles.values() else 0) for p in self._ports
        ]
        return len(ports), ports[:num_devices]

    def ch_open(self, port_number: int) -> int:
        if self._disconnected or port_number not in self._ports:
            return ch.CH_UNABLE_TO_OPEN
        if port_number in self._busy or port_number in self._handles.values():
            return ch.CH_UNABLE_TO_OPEN
        handle = len(self._handles) + 1
        self._handles[handle] = port_number
        return handle

    def ch_close(self, handle: int) -> int:
        if handle not in self._handles:
            return ch.CH_INVALID_HANDLE
        del self._handles[handle]
        return ch.CH_OK

    def ch_spi_configure(self, handle: int, polarity: int, phase: int, bitorder: int, ss_polarity: int) -> int:
        status = self._valid(handle)
        if status == ch.CH_OK:
            self.configured = (polarity, phase, bitorder, ss_polarity)
        return status

    def ch_target_power(self, handle: int, power_flag: int) -> int:
        status = self._valid(handle)
        if status != ch.CH_OK:
            return status
        self.target_power_calls.append(power_flag)
        return power_flag

    def ch_spi_bitrate(self, handle: int, bitrate_khz: int) -> int:
        status = self._valid(handle)
        if status != ch.CH_OK:
            return status
        # The adapter rounds to what its clock divider allows; 8 MHz is its usual ceiling here.
        self.bitrate_khz = max(1, min(int(bitrate_khz), 8000))
        return self.bitrate_khz

    def ch_spi_queue_clear(self, handle: int) -> int:
        status = self._valid(handle)
        if status == ch.CH_OK:
            self._queue.clear()
        return status

    def ch_spi_queue_oe(self, handle: int, oe: int) -> int:
        status = self._valid(handle)
        if status == ch.CH_OK:
            self._queue.append(("oe", int(oe)))
        return status

    def ch_spi_queue_ss(self, handle: int, active: int) -> int:
        status = self._valid(handle)
        if status == ch.CH_OK:
            self._queue.append(("ss", int(active) & 0x07))
        return status

    def ch_spi_queue_array(self, handle: int, data_out: bytes) -> int:
        status = self._valid(handle)
        if status != ch.CH_OK:
            return status
        self._queue.append(("array", bytes(data_out)))
        return len(data_out)

    def ch_spi_queue_delay_ns(self, handle: int, nanoseconds: int) -> int:
        status = self._valid(handle)
        if status != ch.CH_OK:
            return status
        self._queue.append(("delay", max(0, int(nanoseconds))))
        return max(0, int(nanoseconds))

    def ch_spi_batch_length(self, handle: int) -> int:
        status = self._valid(handle)
        if status != ch.CH_OK:
            return status
        return sum(len(arg) for op, arg in self._queue if op == "array")  # type: ignore[arg-type]

    def ch_spi_batch_shift(self, handle: int, num_bytes: int) -> tuple[int, bytes]:
        status = self._valid(handle)
        if status != ch.CH_OK:
            return status, b""
        if not self._queue:
            return ch.CH_SPI_BATCH_EMPTY_QUEUE, b""
        with self._lock:
            miso, duration_s = self._run_queue()
        self.shifts += 1
        if self.realtime:
            time.sleep(duration_s)
        return min(num_bytes, len(miso)), bytes(miso[:num_bytes])

    # -- the emulated bus ------------------------------------------------------------------------
    def _run_queue(self) -> tuple[bytearray, float]:
        miso = bytearray()
        duration_ns = 0.0
        ns_per_byte = 8e6 / (self.bitrate_khz or 1000)
        mode_ok = self.configured == (0, 0, 0, 0)
        selected = 0
        for s in self._state.values():
            s.batch_values = []
        for op, arg in self._queue:
            if op == "ss":
                selected = int(arg)  # type: ignore[arg-type]
            elif op == "delay":
                duration_ns += int(arg)  # type: ignore[arg-type]
                for s in self._state.values():
                    s.delay_since_command_ns += int(arg)  # type: ignore[arg-type]
            elif op == "array":
                data: bytes = arg  # type: ignore[assignment]
                self.mosi_histogram += np.bincount(np.frombuffer(data, dtype=np.uint8), minlength=256)
                duration_ns += len(data) * ns_per_byte
                for s in self._state.values():
                    s.delay_since_command_ns += int(len(data) * ns_per_byte)
                reply = self._transfer(data, selected) if mode_ok else bytes(len(data))
                miso += reply
        for sel, s in self._state.items():
            if s.batch_values:
                self.returned_frames[sel].append(s.batch_values)
        return miso, duration_ns * 1e-9

    def _transfer(self, data: bytes, selected: int) -> bytes:
        chosen = [sel for sel in (0x01, 0x02, 0x04) if selected & sel]
        if not chosen or not data:
            return b"\xff" * len(data)
        if data[0] & 0x80:
            self.commands_sent.append(data[0])
            for sel in chosen:
                if sel in self._present:
                    self._command(sel, data[0])
            if len(chosen) == 1 and chosen[0] in self._present:
                return b"\x00" * len(data)
            return b"\xff" * len(data)
        if len(chosen) > 1:
            return b"\xff" * len(data)
        sel = chosen[0]
        if sel not in self._present:
            return b"\xff" * len(data)
        state = self._state[sel]
        if state.pending is None:
            reply = b"\x00\x00"
        elif state.delay_since_command_ns < MIN_READ_DELAY_NS:
            self.timing_violations += 1
            reply = b"\x00\x00"
            state.batch_values.append(None)
        else:
            reply = state.pending_reply
            state.batch_values.append(state.pending if state.pending >= 0 else None)
        state.pending = None
        return (reply + b"\xff" * len(data))[: len(data)]

    def _command(self, sel: int, cmd: int) -> None:
        state = self._state[sel]
        state.delay_since_command_ns = 0
        if cmd == STREAMING_COMMAND:
            self.streaming_commands += 1
        channel = (cmd >> 1) & 0x3F
        if not ODD_PARITY_OK[cmd]:
            state.pending, state.pending_reply = -1, bytes((ERROR_REPLY_PREFIX, ERROR_CODE_PARITY))
            return
        if channel not in VALID_CHANNELS or cmd == STREAMING_COMMAND:
            state.pending, state.pending_reply = -1, bytes((ERROR_REPLY_PREFIX, ERROR_CODE_UNKNOWN_COMMAND))
            return
        value = int(min(max(self._signal(sel, channel, state.samples), 0), 4095))
        state.samples += 1
        reply = encode_word(value)
        roll = self._rng.random()
        if roll < self.parity_error_rate:
            self.injected_parity[sel] += 1
            reply = bytes((reply[0], reply[1] ^ 0x01))
            state.pending, state.pending_reply = -1, reply
        elif roll < self.parity_error_rate + self.error_reply_rate:
            self.injected_error_replies[sel] += 1
            state.pending, state.pending_reply = -1, bytes((ERROR_REPLY_PREFIX, ERROR_CODE_PARITY))
        else:
            state.pending, state.pending_reply = value, reply
