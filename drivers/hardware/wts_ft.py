"""The Weiss WTS-FT fingertip over USB CDC serial (pyserial)."""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Literal

from drivers.base import WTS_COLS, WTS_ROWS, FingertipFrame, QueuedFingertip
from drivers.clock import Clock
from drivers.errors import DeviceFault, DriverError, ProtocolError
from drivers.fingertips.wts_ft import WTS_FT
from drivers.hardware import wts_protocol as wp
from drivers.hardware.config import WTS_MODE, WTS_RATE_HZ
from drivers.hardware.serial_port import PORT_ERRORS, open_serial

log = logging.getLogger(__name__)

Mode = Literal["stream", "poll"]
MAX_BAD_IN_A_ROW = 25
"""Corrupt packets in a row after which the stream is declared faulty."""
MAX_QUEUED = 4096
"""Frames kept for ``poll``; older ones are dropped if nobody polls (about 10 s at 400 fps)."""


@dataclass(frozen=True)
class WtsInfo:
    """What the device said about itself during the handshake."""

    matrix: wp.MatrixInfo
    sensor_type: str
    tag: str
    system: wp.SystemInfo


class WtsFingertip(QueuedFingertip):
    """One WTS-FT on ``port`` (a device path or pyserial URL).

    Opening stops any acquisition left running, flushes, queries the device
    (matrix info, sensor type, tag, system info) and starts acquisition. In
    ``stream`` mode the device sends frames at ``rate_hz`` by itself; in
    ``poll`` mode (the fallback for firmware that will not stream) a reader
    thread requests single frames at that rate. Frames are timed on ``clock``.
    """

    kind = WTS_FT.name

    def __init__(
        self,
        finger: str,
        port: str,
        clock: Clock,
        rate_hz: float = WTS_RATE_HZ,
        mode: Mode = WTS_MODE,
        reply_timeout_s: float = 1.0,
    ) -> None:
        super().__init__(MAX_QUEUED)
        self.finger = finger
        self.port = port
        self.rate_hz = float(rate_hz)
        self.mode = mode
        self._clock = clock
        self._reply_timeout_s = reply_timeout_s
        self._what = f"WTS-FT {finger} on {port}"
        self._parser = wp.WtsParser()
        self._fault: str | None = None
        self._bad_in_a_row = 0
        self._stop = threading.Event()
        self._serial = open_serial(port, f"WTS-FT {finger}")
        try:
            self.info = self._handshake()
            if mode == "stream":
                self._command(wp.CMD_START_PERIODIC, wp.start_periodic_payload(self.rate_hz))
        except PORT_ERRORS as exc:
            self._serial.close()
            raise DeviceFault(f"{self._what}: lost during the handshake ({exc})") from exc
        except DriverError:
            self._serial.close()
            raise
        target = self._read_stream if mode == "stream" else self._read_polled
        self._thread = threading.Thread(target=self._run, args=(target,), name=f"wts-{finger}", daemon=True)
        self._thread.start()

    # --- Fingertip -------------------------------------------------------
    def fault(self) -> str | None:
        # _run reports what it catches; a reader that ended any other way (a BaseException)
        # must not look like a quiet sensor until the stale-stream limit.
        if self._fault is None and not self._thread.is_alive() and not self._stop.is_set():
            self._fault = f"{self._what}: reader thread stopped unexpectedly"
        return self._fault

    @property
    def stats(self) -> wp.ParserStats:
        """Parser counters (bad CRCs, junk bytes) since the handshake."""
        return self._parser.stats

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        try:
            if self._serial.is_open:  # also after a fault: a corrupt stream may still be running
                self._serial.write(wp.encode_packet(wp.CMD_STOP_PERIODIC))
                self._serial.flush()
        except PORT_ERRORS as exc:
            log.info("%s: could not stop acquisition on close (%s)", self._what, exc)
        finally:
            self._serial.close()

    # --- handshake -------------------------------------------------------
    def _handshake(self) -> WtsInfo:
        # A device left streaming by a previous session: stop it, let the frames
        # already in flight arrive, and throw them away with the stop reply.
        self._serial.write(wp.encode_packet(wp.CMD_STOP_PERIODIC))
        self._await_reply(wp.CMD_STOP_PERIODIC, check_status=False)
        time.sleep(0.02)
        self._serial.reset_input_buffer()
        self._parser = wp.WtsParser()
        matrix = wp.decode_matrix_info(self._command(wp.CMD_MATRIX_INFO))
        if (matrix.res_x, matrix.res_y) != (WTS_COLS, WTS_ROWS):
            raise DeviceFault(
                f"{self._what}: reports a {matrix.res_x}x{matrix.res_y} matrix, a WTS-FT has "
                f"{WTS_COLS}x{WTS_ROWS}; is this the right port?"
            )
        sensor_type = wp.decode_ascii(self._command(wp.CMD_SENSOR_TYPE))
        tag = wp.decode_ascii(self._command(wp.CMD_DEVICE_TAG))
        system = wp.decode_system_info(self._command(wp.CMD_SYSTEM_INFO))
        log.info("%s: %s, tag %r, serial %d", self._what, sensor_type, tag, system.serial)
        return WtsInfo(matrix, sensor_type, tag, system)

    def _command(self, cmd: int, payload: bytes = b"") -> bytes:
        """Send one command and return its reply data (after a success status)."""
        self._serial.write(wp.encode_packet(cmd, payload))
        return self._await_reply(cmd, check_status=True)

    def _await_reply(self, cmd: int, check_status: bool) -> bytes:
        deadline = time.monotonic() + self._reply_timeout_s
        while time.monotonic() < deadline:
            data = self._serial.read(self._serial.in_waiting or 1)
            for packet in self._parser.feed(data):
                if packet.packet_id != cmd:
                    continue  # frames still streaming, stale replies
                if len(packet.payload) < 2:
                    if not check_status:
                        return b""
                    raise DeviceFault(
                        f"{self._what}: reply to 0x{cmd:02X} has no status (an echo?); is this a WTS-FT?"
                    )
                status = wp.reply_status(packet)
                if status == wp.STATUS_PENDING:
                    continue
                if check_status and status != wp.STATUS_SUCCESS:
                    raise DeviceFault(
                        f"{self._what}: command 0x{cmd:02X} failed with status {status} "
                        f"({wp.status_name(status)})"
                    )
                return packet.payload[2:]
        raise DeviceFault(
            f"{self._what}: no reply to command 0x{cmd:02X} within {self._reply_timeout_s} s; "
            "is this port a WTS-FT (try `graspapp devices list`) and is it powered?"
        )

    # --- reader thread ---------------------------------------------------
    def _run(self, target: object) -> None:
        try:
            target()  # type: ignore[operator]
        except PORT_ERRORS as exc:
            if not self._stop.is_set():
                self._fault = f"{self._what}: port vanished ({exc}); check the USB cable and restart the run"
        except Exception as exc:  # noqa: BLE001 - report any reader death as a fault
            log.exception("%s: reader thread died", self._what)
            self._fault = f"{self._what}: reader thread died ({type(exc).__name__}: {exc})"

    def _read_stream(self) -> None:
        while not self._stop.is_set():
            data = self._serial.read(self._serial.in_waiting or 1)
            if data:
                self._accept(data)

    def _read_polled(self) -> None:
        period = 1.0 / self.rate_hz
        request = wp.encode_packet(wp.CMD_READ_FRAME, bytes((0,)))
        next_due = time.monotonic()
        misses = 0
        while not self._stop.is_set():
            self._serial.write(request)
            deadline = time.monotonic() + max(self._reply_timeout_s, period)
            got = False
            while not got and time.monotonic() < deadline and not self._stop.is_set():
                data = self._serial.read(self._serial.in_waiting or 1)
                got = self._accept(data, want=wp.CMD_READ_FRAME) > 0
            misses = 0 if got else misses + 1
            if misses >= 3:
                self._fault = f"{self._what}: stopped answering single-frame requests"
                return
            next_due += period
            self._stop.wait(max(0.0, next_due - time.monotonic()))
            next_due = max(next_due, time.monotonic() - period)

    def _accept(self, data: bytes, want: int = wp.CMD_FRAME) -> int:
        """Parse ``data`` and queue the frames (packets of id ``want``) it completes; returns how many."""
        bad_before = self._parser.stats.bad_crc + self._parser.stats.oversize
        packets = self._parser.feed(data)
        good = 0
        for packet in packets:
            if packet.packet_id != want:
                continue
            try:
                frame = wp.decode_frame(packet)
            except ProtocolError as exc:
                log.debug("%s: %s", self._what, exc)
                continue
            self._queue(FingertipFrame(self.finger, self.kind, frame.cells, frame.timestamp / 1000.0,
                                       self._clock.now()))
            good += 1
        bad = self._parser.stats.bad_crc + self._parser.stats.oversize - bad_before
        self._bad_in_a_row = 0 if good else self._bad_in_a_row + bad
        if self._bad_in_a_row >= MAX_BAD_IN_A_ROW and self._fault is None:
            self._fault = (
                f"{self._what}: {self._bad_in_a_row} corrupt packets in a row; "
                "check the cable, or another program may be using the port"
            )
        return good

