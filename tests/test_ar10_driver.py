"""The AR10 driver against the Maestro emulator over a pseudo-terminal."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from drivers.base import AR10_JOINT_IDS
from drivers.emulators.maestro_emulator import MaestroEmulator
from drivers.errors import DeviceNotFound, DriverError
from drivers.hardware.ar10 import CHANNELS, Ar10Hand
from drivers.hardware.ar10_calibration import Ar10Calibration, JointFit
from tests.waiting import wait_until

TARGETS = np.array([5000.0, 5100, 5200, 5300, 5400, 5500])


@pytest.fixture
def emulator() -> Iterator[MaestroEmulator]:
    em = MaestroEmulator(noise_raw=1.0, seed=3)
    yield em
    em.close()


def _exact_calibration(em: MaestroEmulator) -> Ar10Calibration:
    return Ar10Calibration({j: JointFit(*em.calibration[j]) for j in range(10)})


@pytest.fixture
def hand(emulator: MaestroEmulator) -> Iterator[Ar10Hand]:
    calibration = _exact_calibration(emulator)
    h = Ar10Hand(emulator.device_path, calibration, speed=0, acceleration=0, error_poll_s=0.05)
    yield h
    h.close()


def _servo_targets(em: MaestroEmulator) -> np.ndarray:
    return em.targets()[list(CHANNELS)]


def test_targets_reach_the_mapped_servo_channels(emulator: MaestroEmulator, hand: Ar10Hand) -> None:
    hand.set_targets(TARGETS)
    assert wait_until(lambda: np.array_equal(_servo_targets(emulator), TARGETS))
    np.testing.assert_array_equal(hand.targets(), TARGETS)
    assert CHANNELS == (10, 11, 18, 19, 14, 15)


def test_one_multi_target_packet_per_contiguous_run(emulator: MaestroEmulator, hand: Ar10Hand) -> None:
    before = len(emulator.packets)
    hand.set_targets(np.array([7950, 4200, 6000, 6001, 5000, 5001]))

    def target_packets() -> list[bytes]:  # the error watch's queries interleave with these
        return [p for p in list(emulator.packets)[before:] if p[0] in (0x84, 0x9F)]

    assert wait_until(lambda: len(target_packets()) >= 3)
    sent = target_packets()
    assert sent == [
        bytes.fromhex("9F 02 0A 0E 3E 68 20"),  # ch 10, 11: thumb 7950, 4200
        bytes.fromhex("9F 02 0E 08 27 09 27"),  # ch 14, 15: ring 5000, 5001
        bytes.fromhex("9F 02 12 70 2E 71 2E"),  # ch 18, 19: index 6000, 6001
    ]


def test_targets_are_clamped_to_the_range_and_the_limits(emulator: MaestroEmulator, hand: Ar10Hand) -> None:
    hand.set_targets(np.array([9000, 100, 6000, 6000, 6000, 6000.4]))
    np.testing.assert_array_equal(hand.targets(), [7950, 4200, 6000, 6000, 6000, 6000])
    hand.set_limits(np.full(6, 5000), np.array([7000, 7000, 5500, 7000, 7000, 7000]))
    hand.set_targets(np.array([7950, 4200, 6000, 6000, 4800, 6500]))
    np.testing.assert_array_equal(hand.targets(), [7000, 5000, 5500, 6000, 5000, 6500])
    assert wait_until(lambda: np.array_equal(_servo_targets(emulator), hand.targets()))
    hand.set_limits(np.full(6, 8100), np.full(6, 9000))  # limits beyond the range still clamp to it
    hand.set_targets(np.full(6, 6000))
    np.testing.assert_array_equal(hand.targets(), np.full(6, 7950))
    assert hand.fault() is None


def test_positions_come_from_feedback_through_the_calibration(hand: Ar10Hand) -> None:
    hand.set_targets(TARGETS)
    assert wait_until(lambda: not hand.is_moving())
    # One raw count is ~6.3 units; noise of one count plus rounding stays well inside 25.
    np.testing.assert_allclose(hand.positions(), TARGETS, atol=25)
    raw = hand.raw_feedback()
    assert all(300 < r < 600 for r in raw)


def test_contact_holds_the_measured_position(emulator: MaestroEmulator, hand: Ar10Hand) -> None:
    emulator.set_contact(AR10_JOINT_IDS[2], 6500.0)  # the index proximal meets the object
    hand.set_targets(TARGETS)
    assert wait_until(lambda: not hand.is_moving())
    positions = hand.positions()
    assert abs(positions[2] - 6500) < 25
    assert abs(positions[3] - TARGETS[3]) < 25


def test_speed_limit_makes_motion_take_time(emulator: MaestroEmulator, hand: Ar10Hand) -> None:
    # 3750 units at 10 per 10 ms: about 3.7 s, on the emulator's clock; the checks that it is still
    # moving must come before that, so the motion is long enough for a starved test thread.
    hand.set_speed(10, 0)
    hand.set_targets(np.full(6, 4200.0))
    assert hand.is_moving()
    partway = emulator.servo_positions()[list(CHANNELS)]
    assert np.all(partway > 4200)
    assert wait_until(lambda: not hand.is_moving())
    np.testing.assert_array_equal(emulator.servo_positions()[list(CHANNELS)], np.full(6, 4200))


def test_a_malformed_packet_on_the_line_becomes_a_fault(emulator: MaestroEmulator, hand: Ar10Hand) -> None:
    hand.set_targets(TARGETS)
    assert wait_until(lambda: np.array_equal(_servo_targets(emulator), TARGETS))
    fd = os.open(emulator.device_path, os.O_WRONLY | os.O_NOCTTY)
    try:
        os.write(fd, b"\x05")  # a stray data byte from another writer
    finally:
        os.close(fd)
    assert wait_until(lambda: hand.fault() is not None)
    fault = hand.fault()
    assert "serial protocol error" in fault
    assert emulator.device_path in fault
    assert "home" in fault
    np.testing.assert_array_equal(_servo_targets(emulator), np.full(6, 7950))


def test_a_session_of_commands_sends_nothing_malformed(emulator: MaestroEmulator, hand: Ar10Hand) -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        hand.set_targets(rng.uniform(3000, 9000, 6))
        hand.positions()
        hand.is_moving()
    hand.set_speed(20, 10)
    last = bytes.fromhex("89 0F 0A 00")  # the acceleration of channel 15, the last one sent
    assert wait_until(lambda: last in emulator.packets)
    assert emulator.errors == 0
    assert hand.fault() is None


def test_port_vanishing_is_a_fault(emulator: MaestroEmulator, hand: Ar10Hand) -> None:
    emulator.close()
    assert wait_until(lambda: hand.fault() is not None)
    assert emulator.device_path in hand.fault()


def test_bad_inputs_are_refused(hand: Ar10Hand) -> None:
    with pytest.raises(ValueError, match="6 values"):
        hand.set_targets(np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        hand.set_targets(np.array([6000, np.nan, 6000, 6000, 6000, 6000]))
    with pytest.raises(ValueError, match="s_min <= s_max"):
        hand.set_limits(np.full(6, 7000), np.full(6, 6000))


def test_missing_port_and_missing_calibration(tmp_path: Path, emulator: MaestroEmulator) -> None:
    with pytest.raises(DeviceNotFound, match=str(tmp_path)):
        Ar10Hand(str(tmp_path / "ttyACM9"), None)
    h = Ar10Hand(emulator.device_path, None)
    try:
        with pytest.raises(DriverError, match="calibrate ar10"):
            h.positions()
    finally:
        h.close()
