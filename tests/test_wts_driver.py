"""The WTS-FT driver against the byte-exact emulator over a pseudo-terminal."""

from __future__ import annotations

import os
from collections.abc import Iterator

import numpy as np
import pytest

from drivers.clock import ManualClock
from drivers.emulators.wts_emulator import WtsEmulator
from drivers.errors import DeviceFault, DeviceNotFound
from drivers.hardware import wts_protocol as wp
from drivers.hardware.wts_ft import WtsFingertip
from tests.waiting import wait_until

PATTERN = np.arange(32) * 100


@pytest.fixture
def emulator() -> Iterator[WtsEmulator]:
    em = WtsEmulator(pattern=PATTERN, tag="thumb-tip", serial_number=4242)
    yield em
    em.close()


@pytest.fixture
def clock() -> ManualClock:
    return ManualClock(12.5)


def _collect(tip: WtsFingertip, n: int) -> list:
    frames: list = []
    wait_until(lambda: frames.extend(tip.poll()) or len(frames) >= n)
    return frames


def test_handshake_stops_queries_then_starts(emulator: WtsEmulator, clock: ManualClock) -> None:
    tip = WtsFingertip("thumb", emulator.device_path, clock, rate_hz=250)
    try:
        assert list(emulator.commands)[:6] == [
            wp.CMD_STOP_PERIODIC, wp.CMD_MATRIX_INFO, wp.CMD_SENSOR_TYPE,
            wp.CMD_DEVICE_TAG, wp.CMD_SYSTEM_INFO, wp.CMD_START_PERIODIC,
        ]
        assert (tip.info.matrix.res_x, tip.info.matrix.res_y) == (4, 8)
        assert tip.info.tag == "thumb-tip"
        assert tip.info.system.serial == 4242
        assert wait_until(lambda: emulator.streaming)
    finally:
        tip.close()
    assert wait_until(lambda: not emulator.streaming), "close must stop acquisition"


def test_streamed_frames_carry_the_cells_and_the_rig_clock(emulator: WtsEmulator, clock: ManualClock) -> None:
    tip = WtsFingertip("index", emulator.device_path, clock, rate_hz=200)
    try:
        # The reader thread runs from the constructor, so a frame may already be in: None or its time.
        assert tip.last_receive_time() in (None, 12.5)
        frames = _collect(tip, 5)
        assert len(frames) >= 5
        for frame in frames:
            assert frame.kind == "wts_ft" and frame.finger == "index"
            assert frame.values.dtype == np.uint16 and frame.values.shape == (32,)
            np.testing.assert_array_equal(frame.values, PATTERN)
            assert frame.receive_time_s == 12.5
        stamps = [f.device_time_s for f in frames]
        assert stamps == sorted(stamps)
        assert tip.last_receive_time() == 12.5
        # Scripted contact: a pressed patch shows up in the next frames.
        pressed = np.zeros(32)
        pressed[[9, 10, 13, 14]] = 3000
        emulator.set_pattern(pressed)
        clock.set(20.0)
        assert wait_until(lambda: any(f.values[9] == 3000 and f.receive_time_s == 20.0 for f in tip.poll()))
        assert tip.fault() is None
    finally:
        tip.close()


def test_bad_crc_frames_are_counted_and_dropped(emulator: WtsEmulator, clock: ManualClock) -> None:
    tip = WtsFingertip("ring", emulator.device_path, clock, rate_hz=200)
    try:
        _collect(tip, 2)
        emulator.inject_junk(b"\x01\x02junk")
        emulator.inject_bad_crc(3)
        assert wait_until(lambda: tip.stats.bad_crc >= 3)
        sent_before = emulator.frames_sent
        assert wait_until(lambda: emulator.frames_sent > sent_before + 3)
        frames = _collect(tip, 3)
        assert all(np.array_equal(f.values, PATTERN) for f in frames)
        assert tip.stats.junk_bytes >= 6
        assert tip.fault() is None
    finally:
        tip.close()


def test_a_device_still_streaming_from_a_previous_session(clock: ManualClock) -> None:
    em = WtsEmulator(pattern=PATTERN, streaming_rate_hz=400)
    try:
        assert wait_until(lambda: em.frames_sent > 20)  # stale frames queue up in the pty
        tip = WtsFingertip("thumb", em.device_path, clock, rate_hz=100)
        try:
            assert em.commands[0] == wp.CMD_STOP_PERIODIC
            assert tip.info.sensor_type == "WTS0408-34"
            assert len(_collect(tip, 3)) >= 3
        finally:
            tip.close()
    finally:
        em.close()


def test_poll_mode_requests_single_frames(clock: ManualClock) -> None:
    em = WtsEmulator(pattern=lambda t: np.full(32, 77))
    try:
        tip = WtsFingertip("thumb", em.device_path, clock, rate_hz=100, mode="poll")
        try:
            frames = _collect(tip, 3)
            assert frames and all(f.values[0] == 77 for f in frames)
            assert wp.CMD_READ_FRAME in em.commands
            assert wp.CMD_START_PERIODIC not in em.commands
            assert not em.streaming
        finally:
            tip.close()
    finally:
        em.close()


def test_port_vanishing_is_a_fault_naming_the_port(clock: ManualClock) -> None:
    em = WtsEmulator(pattern=PATTERN)
    path = em.device_path
    tip = WtsFingertip("index", path, clock, rate_hz=200)
    try:
        _collect(tip, 1)
        em.close()
        assert wait_until(lambda: tip.fault() is not None)
        assert path in tip.fault()
        assert "index" in tip.fault()
    finally:
        tip.close()
        em.close()


def test_missing_port_is_device_not_found() -> None:
    with pytest.raises(DeviceNotFound, match="/dev/does-not-exist"):
        WtsFingertip("thumb", "/dev/does-not-exist", ManualClock())


def test_a_silent_port_times_out_with_a_hint(clock: ManualClock) -> None:
    master, slave = os.openpty()
    try:
        with pytest.raises(DeviceFault, match="no reply.*WTS-FT"):
            WtsFingertip("ring", os.ttyname(slave), clock, reply_timeout_s=0.2)
    finally:
        os.close(master)
        os.close(slave)


def test_loopback_url_is_accepted_and_echo_is_not_a_device(clock: ManualClock) -> None:
    # loop:// echoes the stop command back: the id matches but there is no status,
    # then the matrix-info query gets its own request back without a status.
    with pytest.raises(DeviceFault, match="loop://.*no status"):
        WtsFingertip("thumb", "loop://", clock, reply_timeout_s=0.2)


class BrokenClock(ManualClock):
    """A clock that fails once frames start arriving: the reader thread must report it."""

    def now(self) -> float:
        raise RuntimeError("clock exploded")


def test_reader_thread_death_is_a_fault(emulator: WtsEmulator) -> None:
    tip = WtsFingertip("ring", emulator.device_path, BrokenClock(), rate_hz=200)
    try:
        assert wait_until(lambda: tip.fault() is not None)
        assert "reader thread died" in tip.fault() and "clock exploded" in tip.fault()
        assert emulator.device_path in tip.fault()
    finally:
        tip.close()


def test_a_stream_of_corrupt_packets_is_a_fault(emulator: WtsEmulator, clock: ManualClock) -> None:
    tip = WtsFingertip("thumb", emulator.device_path, clock, rate_hz=400)
    try:
        _collect(tip, 1)
        emulator.inject_bad_crc(1000)
        assert wait_until(lambda: tip.fault() is not None)
        assert "corrupt packets in a row" in tip.fault() and emulator.device_path in tip.fault()
    finally:
        tip.close()
