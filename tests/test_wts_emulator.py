"""The WTS-FT emulator byte for byte: every command of the table, over a raw serial port."""

from __future__ import annotations

import struct
from collections.abc import Iterator

import numpy as np
import pytest
import serial

from drivers.emulators.wts_emulator import WtsEmulator, named_pattern
from drivers.hardware import wts_protocol as wp
from tests.waiting import DEADLINE_S, wait_until


@pytest.fixture
def port() -> Iterator[tuple[WtsEmulator, serial.Serial]]:
    em = WtsEmulator(pattern=np.full(32, 5), tag="ring", serial_number=0x01020304)
    link = serial.serial_for_url(em.device_path, timeout=DEADLINE_S)
    yield em, link
    link.close()
    em.close()


def _ask(link: serial.Serial, cmd: int, payload: bytes = b"", size: int | None = None) -> bytes:
    link.write(wp.encode_packet(cmd, payload))
    head = link.read(6)
    assert head[:4] == wp.PREAMBLE + bytes((cmd,))
    (n,) = struct.unpack_from("<H", head, 4)
    rest = link.read(n + 2)
    assert wp.crc16(head + rest) == 0
    if size is not None:
        assert n == size
    return rest[:-2]


def test_matrix_info_reply_is_byte_exact(port: tuple[WtsEmulator, serial.Serial]) -> None:
    _, link = port
    assert _ask(link, wp.CMD_MATRIX_INFO) == bytes.fromhex("0000 0400 0800 5401 5401 FF0F")


def test_every_command_in_the_table(port: tuple[WtsEmulator, serial.Serial]) -> None:
    em, link = port
    assert _ask(link, wp.CMD_SENSOR_TYPE)[2:] == b"WTS0408-34"
    assert _ask(link, wp.CMD_DEVICE_TAG)[2:] == b"ring"
    assert struct.unpack("<Hh", _ask(link, wp.CMD_TEMPERATURE)) == (0, 312)
    assert struct.unpack("<HBBHI", _ask(link, wp.CMD_SYSTEM_INFO))[4] == 0x01020304
    single = _ask(link, wp.CMD_READ_FRAME, b"\x00", size=71)
    assert wp.decode_frame(wp.Packet(wp.CMD_READ_FRAME, single)).cells.tolist() == [5] * 32
    rle = _ask(link, wp.CMD_READ_FRAME, b"\x01")
    assert len(rle) < 71 and wp.decode_frame(wp.Packet(wp.CMD_READ_FRAME, rle)).cells.tolist() == [5] * 32
    assert _ask(link, wp.CMD_START_PERIODIC, b"\x00\x0a\x00") == b"\x00\x00"
    assert wait_until(lambda: em.frames_sent >= 2)
    assert _ask_skipping_frames(link, wp.CMD_START_PERIODIC, b"\x00\x0a\x00") == b"\x04\x00"  # already running
    assert _ask_skipping_frames(link, wp.CMD_STOP_PERIODIC) == b"\x00\x00"
    assert not em.streaming
    assert _ask_skipping_frames(link, 0x7E) == struct.pack("<H", wp.STATUS_CMD_UNKNOWN)
    assert _ask_skipping_frames(link, wp.CMD_READ_FRAME) == struct.pack("<H", wp.STATUS_NOT_ENOUGH_PARAMS)


def _ask_skipping_frames(link: serial.Serial, cmd: int, payload: bytes = b"") -> bytes:
    link.write(wp.encode_packet(cmd, payload))
    parser = wp.WtsParser()
    while True:
        data = link.read(link.in_waiting or 1)
        assert data, "no reply"
        for packet in parser.feed(data):
            if packet.packet_id == cmd:
                return packet.payload


def test_periodic_frames_at_the_set_rate_are_77_bytes(port: tuple[WtsEmulator, serial.Serial]) -> None:
    em, link = port
    _ask(link, wp.CMD_START_PERIODIC, b"\x00\x05\x00")
    frame = link.read(77)
    assert frame[:6] == wp.PREAMBLE + b"\x00" + struct.pack("<H", 69)
    assert wp.crc16(frame) == 0
    assert struct.unpack_from("<H", frame, 11 + 2 * 31)[0] == 5


def test_corrupted_host_packets_are_counted(port: tuple[WtsEmulator, serial.Serial]) -> None:
    em, link = port
    bad = bytearray(wp.encode_packet(wp.CMD_MATRIX_INFO))
    bad[-1] ^= 0xFF
    link.write(bytes(bad))
    assert _ask(link, wp.CMD_DEVICE_TAG)[2:] == b"ring"
    assert em.host_bad_crc == 1


def test_named_patterns() -> None:
    press = named_pattern("press")
    assert callable(press) and press(0.0).max() == 0 and press(1.0).max() == 2500 and press(3.0).max() == 0
    assert np.all(named_pattern("const:700") == 700)
    for bad in ("const:x", "const:5000", "squeeze"):
        with pytest.raises(ValueError, match="pattern"):
            named_pattern(bad)
