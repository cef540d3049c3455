"""Weiss WTS-FT serial protocol: CRC, packet encoding, a stream parser, frame decoding.

Pure functions and one small stateful parser, no I/O, so that the driver, the
emulator and the benchmark share exactly the same byte handling.

Packet, both directions: ``AA AA AA | id u8 | size u16 LE | payload | crc u16 LE``.
The CRC uses the MSB-first CRC-CCITT table of polynomial 0x1021 but is applied
in the reflected form (``crc = T[(crc ^ b) & 0xFF] ^ (crc >> 8)``, start
0xFFFF, no final XOR) over everything from the first ``AA`` to the end of the
payload; no catalogued CRC-16 preset matches, so it is generated here.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from drivers.base import WTS_CELLS
from drivers.errors import ProtocolError

PREAMBLE = b"\xaa\xaa\xaa"
HEADER_SIZE = 6
"""Preamble, id and size: the bytes before the payload."""
CRC_SIZE = 2
MAX_PAYLOAD = 256
"""Largest payload the parser accepts (bytes). The longest known reply (a
single frame) carries 71; a larger size field means the preamble was found in
noise, and waiting for that many bytes would hold back the frames behind it."""

CMD_FRAME = 0x00
CMD_READ_FRAME = 0x20
CMD_START_PERIODIC = 0x21
CMD_STOP_PERIODIC = 0x22
CMD_MATRIX_INFO = 0x30
CMD_SENSOR_TYPE = 0x38
CMD_TEMPERATURE = 0x46
CMD_SYSTEM_INFO = 0x50
CMD_DEVICE_TAG = 0x52

FLAG_RLE = 0x01
CELL_MASK = 0x0FFF

STATUS_NAMES: tuple[str, ...] = (
    "E_SUCCESS",
    "E_NOT_AVAILABLE",
    "E_NO_SENSOR",
    "E_NOT_INITIALIZED",
    "E_ALREADY_RUNNING",
    "E_FEATURE_NOT_SUPPORTED",
    "E_INCONSISTENT_DATA",
    "E_TIMEOUT",
    "E_READ_ERROR",
    "E_WRITE_ERROR",
    "E_INSUFFICIENT_RESOURCES",
    "E_CHECKSUM_ERROR",
    "E_NO_PARAM_EXPECTED",
    "E_NOT_ENOUGH_PARAMS",
    "E_CMD_UNKNOWN",
    "E_CMD_FORMAT_ERROR",
    "E_ACCESS_DENIED",
    "E_ALREADY_OPEN",
    "E_CMD_FAILED",
    "E_CMD_ABORTED",
    "E_INVALID_HANDLE",
    "E_NOT_FOUND",
    "E_NOT_OPEN",
    "E_IO_ERROR",
    "E_INVALID_PARAMETER",
    "E_INDEX_OUT_OF_BOUNDS",
    "E_CMD_PENDING",
    "E_OVERRUN",
    "E_RANGE_ERROR",
    "E_AXIS_BLOCKED",
    "E_FILE_EXISTS",
)
"""Reply status codes 0..30 (the table of Weiss's gripper protocols)."""

STATUS_SUCCESS = 0
STATUS_NOT_ENOUGH_PARAMS = 13
STATUS_CMD_UNKNOWN = 14
STATUS_PENDING = 26


def status_name(code: int) -> str:
    """The symbolic name of a reply status, or ``E_UNKNOWN_<code>`` outside the table."""
    return STATUS_NAMES[code] if 0 <= code < len(STATUS_NAMES) else f"E_UNKNOWN_{code}"


def _make_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


CRC_TABLE: tuple[int, ...] = _make_table()
"""MSB-first CRC-CCITT (0x1021) table, T[i] = crc of byte i shifted in from the top."""


def crc16(data: bytes | bytearray | memoryview, crc: int = 0xFFFF) -> int:
    """The WTS CRC of ``data`` (a 16-bit integer; sent little-endian)."""
    table = CRC_TABLE
    for b in bytes(data):
        crc = table[(crc ^ b) & 0xFF] ^ (crc >> 8)
    return crc


def encode_packet(packet_id: int, payload: bytes = b"") -> bytes:
    """A complete packet: preamble, id, size, payload and CRC."""
    if not 0 <= packet_id <= 0xFF:
        raise ValueError(f"packet id {packet_id} is not a byte")
    if len(payload) > 0xFFFF:
        raise ValueError(f"payload of {len(payload)} bytes does not fit a u16 size")
    body = PREAMBLE + bytes((packet_id,)) + struct.pack("<H", len(payload)) + bytes(payload)
    return body + struct.pack("<H", crc16(body))


@dataclass(frozen=True, slots=True)
class Packet:
    """One packet that passed its CRC check."""

    packet_id: int
    payload: bytes


@dataclass
class ParserStats:
    """What the parser threw away, cumulative."""

    packets: int = 0
    bad_crc: int = 0
    oversize: int = 0
    junk_bytes: int = 0


class WtsParser:
    """Incremental packet parser: ``feed`` any chunk of bytes, get whole packets back.

    Never raises on input. Bytes before a preamble are skipped (counted as
    junk); a packet whose CRC fails, or whose size field exceeds
    ``max_payload``, is dropped and the search resumes one byte after its
    preamble start, so a real packet hidden inside it is still found; in a run
    of more than three ``AA`` the last three are the preamble. The
    packets returned do not depend on how the stream was split into chunks.
    """

    def __init__(self, max_payload: int = MAX_PAYLOAD) -> None:
        self.max_payload = max_payload
        self.stats = ParserStats()
        self._buf = bytearray()

    def feed(self, data: bytes | bytearray | memoryview) -> list[Packet]:
        buf = self._buf
        buf += data
        out: list[Packet] = []
        stats = self.stats
        pos = 0
        end = len(buf)
        while True:
            start = buf.find(PREAMBLE, pos)
            if start < 0:
                # Keep up to two trailing AA bytes: they may begin the next preamble.
                keep = end
                while keep > pos and end - keep < 2 and buf[keep - 1] == 0xAA:
                    keep -= 1
                stats.junk_bytes += keep - pos
                pos = keep
                break
            stats.junk_bytes += start - pos
            pos = start
            if end - start < HEADER_SIZE:
                break
            if buf[start + 3] == 0xAA:
                # A run of four or more AA: the preamble is its last three (no id is 0xAA).
                stats.junk_bytes += 1
                pos = start + 1
                continue
            size = buf[start + 4] | (buf[start + 5] << 8)
            if size > self.max_payload:
                stats.oversize += 1
                stats.junk_bytes += 1
                pos = start + 1
                continue
            total = HEADER_SIZE + size + CRC_SIZE
            if end - start < total:
                break
            packet = memoryview(buf)[start : start + total]
            ok = crc16(packet) == 0
            packet.release()
            if ok:
                body = bytes(buf[start + HEADER_SIZE : start + HEADER_SIZE + size])
                out.append(Packet(buf[start + 3], body))
                stats.packets += 1
                pos = start + total
            else:
                stats.bad_crc += 1
                stats.junk_bytes += 1
                pos = start + 1
        del buf[:pos]
        return out

    def pending(self) -> int:
        """Bytes held back waiting for the rest of a packet."""
        return len(self._buf)


@dataclass(frozen=True, slots=True)
class WtsFrame:
    """One decoded tactile frame: device timestamp (probably ms), flags, 32 cells (0..4095)."""

    timestamp: int
    flags: int
    cells: np.ndarray


def decode_cells(data: bytes, rle: bool, n_cells: int = WTS_CELLS) -> np.ndarray:
    """Cells from their wire form; raises ProtocolError unless exactly ``n_cells`` result.

    RLE units: value = unit & 0x0FFF, repeat count = unit >> 12. A count of 0
    is read as a single cell (so uncompressed data decodes the same either
    way); the protocol description does not say whether a count means copies or extra copies.
    """
    if len(data) % 2:
        raise ProtocolError(f"cell data has an odd length ({len(data)} bytes)")
    units = np.frombuffer(data, dtype="<u2")
    if not rle:
        if len(units) != n_cells:
            raise ProtocolError(f"frame has {len(units)} cells, expected {n_cells}")
        return (units & CELL_MASK).astype(np.uint16)
    counts = np.maximum(units >> 12, 1)
    if int(counts.sum()) != n_cells:
        raise ProtocolError(f"RLE frame expands to {int(counts.sum())} cells, expected {n_cells}")
    return np.repeat(units & CELL_MASK, counts).astype(np.uint16)


def encode_cells(cells: np.ndarray, rle: bool) -> bytes:
    """Wire form of ``cells`` (each clipped to 12 bits); RLE runs of up to 15."""
    values = np.clip(np.asarray(cells, dtype=np.int64), 0, CELL_MASK).astype(np.uint16)
    if not rle:
        return values.astype("<u2").tobytes()
    units: list[int] = []
    i = 0
    while i < len(values):
        run = 1
        while i + run < len(values) and run < 15 and values[i + run] == values[i]:
            run += 1
        units.append(int(values[i]) | (run << 12))
        i += run
    return np.asarray(units, dtype="<u2").tobytes()


def decode_frame(packet: Packet) -> WtsFrame:
    """A periodic frame (id 0x00, no status) or a single-frame reply (id 0x20, status 0).

    Raises ProtocolError for any other packet, a failure status or a malformed body.
    """
    payload = packet.payload
    if packet.packet_id == CMD_FRAME:
        body = payload
    elif packet.packet_id == CMD_READ_FRAME:
        status = reply_status(packet)
        if status != STATUS_SUCCESS:
            raise ProtocolError(f"single-frame reply has status {status} ({status_name(status)})")
        body = payload[2:]
    else:
        raise ProtocolError(f"packet id 0x{packet.packet_id:02X} is not a frame")
    if len(body) < 5:
        raise ProtocolError(f"frame body of {len(body)} bytes is shorter than its 5-byte header")
    timestamp, flags = struct.unpack_from("<IB", body)
    return WtsFrame(timestamp, flags, decode_cells(body[5:], bool(flags & FLAG_RLE)))


def reply_status(packet: Packet) -> int:
    """The u16 status a command reply starts with; ProtocolError if the payload is too short."""
    if len(packet.payload) < 2:
        raise ProtocolError(f"reply 0x{packet.packet_id:02X} has no status ({len(packet.payload)} bytes)")
    return packet.payload[0] | (packet.payload[1] << 8)


def encode_frame_payload(timestamp: int, cells: np.ndarray, rle: bool = False) -> bytes:
    """Body of a frame (after any status): timestamp u32, flags u8, cells."""
    return struct.pack("<IB", timestamp & 0xFFFFFFFF, FLAG_RLE if rle else 0) + encode_cells(cells, rle)


def encode_reply(packet_id: int, status: int, data: bytes = b"") -> bytes:
    """A command reply: same id, u16 status, then ``data``."""
    return encode_packet(packet_id, struct.pack("<H", status) + data)


def start_periodic_payload(rate_hz: float, rle: bool = False) -> bytes:
    """Request of 0x21: flags u8 and the delay between frames (u16 ms, at least 1)."""
    if not rate_hz > 0:
        raise ValueError(f"frame rate must be positive (got {rate_hz} Hz)")
    delay_ms = max(1, min(0xFFFF, round(1000.0 / rate_hz)))
    return struct.pack("<BH", FLAG_RLE if rle else 0, delay_ms)


@dataclass(frozen=True, slots=True)
class MatrixInfo:
    """Reply of 0x30; cell sizes in 10 µm units."""

    res_x: int
    res_y: int
    cell_width: int
    cell_height: int
    full_scale: int


def decode_matrix_info(data: bytes) -> MatrixInfo:
    if len(data) < 10:
        raise ProtocolError(f"matrix info has {len(data)} bytes, expected 10")
    return MatrixInfo(*struct.unpack_from("<5H", data))


@dataclass(frozen=True, slots=True)
class SystemInfo:
    """Reply of 0x50."""

    device_type: int
    hw_rev: int
    firmware: int
    serial: int


def decode_system_info(data: bytes) -> SystemInfo:
    if len(data) < 8:
        raise ProtocolError(f"system info has {len(data)} bytes, expected 8")
    return SystemInfo(*struct.unpack_from("<BBHI", data))


def decode_ascii(data: bytes) -> str:
    """ASCII replies (sensor type, tag) are not NUL-terminated; drop any padding anyway."""
    return data.split(b"\x00", 1)[0].decode("ascii", errors="replace")
