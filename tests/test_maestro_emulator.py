"""The Maestro emulator byte for byte: compact and Pololu forms, replies, error bits, motion."""

from __future__ import annotations

import struct
from collections.abc import Iterator

import pytest
import serial

from drivers.emulators.maestro_emulator import MaestroEmulator
from drivers.hardware import maestro_protocol as mp
from tests.waiting import DEADLINE_S, wait_until


@pytest.fixture
def port() -> Iterator[tuple[MaestroEmulator, serial.Serial]]:
    em = MaestroEmulator(calibration={j: (8250.0, -6.25) for j in range(10)}, noise_raw=0.0)
    link = serial.serial_for_url(em.device_path, timeout=DEADLINE_S)
    yield em, link
    link.close()
    em.close()


def _pololu(compact: bytes, device: int = mp.DEFAULT_DEVICE) -> bytes:
    """A compact packet in the Pololu protocol's form, for controller ``device`` (the driver sends none)."""
    return bytes((mp.POLOLU_START, device, compact[0] & 0x7F)) + compact[1:]


def _u16(link: serial.Serial, request: bytes) -> int:
    link.write(request)
    reply = link.read(2)
    assert len(reply) == 2
    return struct.unpack("<H", reply)[0]


def test_compact_and_pololu_targets(port: tuple[MaestroEmulator, serial.Serial]) -> None:
    em, link = port
    link.write(mp.set_target(12, 6000) + _pololu(mp.set_target(13, 5000)))
    link.write(_pololu(mp.set_target(14, 4500), device=3))  # another controller's packet
    assert _u16(link, mp.get_position(12)) == 6000  # speed 0: the pulse jumps
    assert _u16(link, _pololu(mp.get_position(13))) == 5000
    assert _u16(link, mp.get_position(14)) == 7950
    assert _u16(link, mp.get_errors()) == 0
    link.write(bytes((mp.CMD_GO_HOME,)))
    assert _u16(link, mp.get_position(12)) == 7950
    assert list(em.packets)[-2:] == [bytes((mp.CMD_GO_HOME,)), mp.get_position(12)]


def test_feedback_is_the_inverse_calibration(port: tuple[MaestroEmulator, serial.Serial]) -> None:
    _, link = port
    link.write(mp.set_target(10, 5750))
    assert _u16(link, mp.get_position(0)) == 400  # (5750 - 8250) / -6.25


def test_malformed_packets_set_the_protocol_bit_and_send_servos_home(
    port: tuple[MaestroEmulator, serial.Serial],
) -> None:
    em, link = port
    link.write(mp.set_target(10, 5000))
    assert _u16(link, mp.get_position(10)) == 5000
    for malformed in (b"\x05", b"\xaa\x0c\x84\x00\x70\x2e", b"\x84\x00\x70\x84\x00\x70\x2e",
                      b"\x84\x30\x70\x2e", b"\xd0", bytes.fromhex("9F 02 17 00 00 00 00")):
        link.write(malformed)
        assert _u16(link, mp.get_errors()) == mp.ERR_PROTOCOL, malformed.hex()
        assert _u16(link, mp.get_errors()) == 0, "reading clears the bits"
    assert _u16(link, mp.get_position(10)) == 7950  # home


def test_speed_limited_motion_and_moving_state(port: tuple[MaestroEmulator, serial.Serial]) -> None:
    em, link = port
    # 3000 units at 100 / 10 ms: 0.3 s. One write, so the emulator reads the queries with the target
    # (motion runs on its clock: a test thread starved for 0.3 s between writes saw it done).
    link.write(mp.set_speed(11, 100) + mp.set_target(11, 4950) + mp.get_moving_state() + mp.get_position(11))
    assert link.read(1) == b"\x01"
    reply = link.read(2)
    assert len(reply) == 2 and 4950 < struct.unpack("<H", reply)[0] <= 7950
    assert wait_until(lambda: em.servo_positions()[11] == 4950)
    link.write(mp.get_moving_state())
    assert link.read(1) == b"\x00"


def test_acceleration_limited_motion_arrives_without_overshoot(port: tuple[MaestroEmulator, serial.Serial]) -> None:
    em, link = port
    link.write(mp.set_acceleration(10, 255) + mp.set_target(10, 4200))
    seen: list[float] = []
    assert wait_until(lambda: seen.append(em.servo_positions()[10]) or seen[-1] == 4200)
    assert min(seen) == 4200 and seen == sorted(seen, reverse=True)


def test_dead_feedback_and_contact_hooks() -> None:
    em = MaestroEmulator(dead_feedback=[2], noise_raw=0.0, calibration={j: (8250.0, -6.25) for j in range(10)})
    link = serial.serial_for_url(em.device_path, timeout=DEADLINE_S)
    try:
        first = _u16(link, mp.get_position(2))
        link.write(mp.set_target(12, 4500))
        assert _u16(link, mp.get_position(2)) == first < 8
        em.set_contact(3, 6000.0)
        link.write(mp.set_target(13, 4500))
        assert _u16(link, mp.get_position(3)) == 360  # held at 6000: (6000 - 8250) / -6.25
        assert em.joint_position(3) == 6000.0
        assert em.servo_positions()[13] == 4500  # the pulse went on
    finally:
        link.close()
        em.close()


def test_serial_timeout_sends_servos_home() -> None:
    em = MaestroEmulator(serial_timeout_s=0.05)
    link = serial.serial_for_url(em.device_path, timeout=DEADLINE_S)
    try:
        link.write(mp.set_target(10, 5000))
        assert wait_until(lambda: em.errors & mp.ERR_TIMEOUT)
        assert _u16(link, mp.get_errors()) & mp.ERR_TIMEOUT
        assert em.targets()[10] == 7950
    finally:
        link.close()
        em.close()
