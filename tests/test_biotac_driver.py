"""BioTac SP driver against the emulated Cheetah bus (tests/cheetah_mock.py)."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.base import BIOTAC_FRAME_CHANNELS
from drivers.clock import ManualClock, WallClock
from drivers.errors import DeviceNotFound, DriverError
from drivers.hardware import biotac_protocol as bp
from drivers.hardware.biotac import BioTacFingertip, open_biotacs
from drivers.hardware.cheetah import CheetahLibrary
from tests.cheetah_mock import MockCheetah, resting_signal
from tests.waiting import wait_for

SELECTS = {"thumb": 0x01, "index": 0x02, "ring": 0x04}
SCHEDULE = bp.frame_schedule()


def _open(mock: MockCheetah, selects: dict[str, int] = SELECTS, clock=None) -> dict[str, BioTacFingertip]:
    tips = open_biotacs("/nonexistent/cheetah.so", selects, clock or WallClock(), api=mock)
    return tips  # type: ignore[return-value]


def _collect(tips: dict[str, BioTacFingertip], n_frames: int) -> dict[str, list]:
    got: dict[str, list] = {f: [] for f in tips}

    def enough() -> bool:
        for f, t in tips.items():
            got[f].extend(t.poll())
        return all(len(v) >= n_frames for v in got.values())

    wait_for(enough)
    for t in tips.values():
        t.close()
    for f, t in tips.items():
        got[f].extend(t.poll())
    return got


def test_frames_per_finger_match_the_scripted_signal() -> None:
    mock = MockCheetah()
    tips = _open(mock)
    assert list(tips) == ["thumb", "index", "ring"]
    got = _collect(tips, 5)
    for finger, frames in got.items():
        sel = SELECTS[finger]
        # One frame per shift, none lost, in order.
        assert len(frames) == len(mock.returned_frames[sel])
        for j, frame in enumerate(frames):
            assert frame.kind == "biotac_sp" and frame.finger == finger
            assert frame.values.dtype == np.uint16 and frame.values.shape == (len(BIOTAC_FRAME_CHANNELS),)
            expected = [resting_signal(sel, ch, j * 54 + i) for i, ch in enumerate(SCHEDULE)]
            assert frame.values.tolist() == expected
        times = [f.receive_time_s for f in frames]
        assert times == sorted(times)
        assert tips[finger].fault() is None


def test_command_bytes_bus_setup_and_no_streaming_byte() -> None:
    mock = MockCheetah()
    tips = _open(mock)
    _collect(tips, 3)
    assert mock.configured == (0, 0, 0, 0)  # mode 0, MSB first, selects active low
    assert mock.bitrate_khz == 4400
    assert mock.target_power_calls == [1, 0]  # powered for the run, off on close
    sent = list(mock.commands_sent)
    assert len(sent) == 54 * mock.shifts
    assert sent[:54] == list(bp.frame_commands())
    assert mock.mosi_histogram[bp.STREAMING_COMMAND] == 0
    assert mock.streaming_commands == 0
    assert mock.timing_violations == 0  # every read ≥ 50 µs after its command
    assert mock._handles == {}  # closed


def test_receive_time_comes_from_the_injected_clock() -> None:
    clock = ManualClock(123.0)
    tips = _open(MockCheetah(), {"index": 0x02}, clock=clock)
    got = _collect(tips, 2)
    assert all(f.receive_time_s == 123.0 for f in got["index"])
    assert tips["index"].last_receive_time() == 123.0


def test_parity_errors_and_error_replies_are_counted_not_raised() -> None:
    mock = MockCheetah(parity_error_rate=0.03, error_reply_rate=0.02, seed=7)
    tips = _open(mock)
    got = _collect(tips, 20)
    for finger, tip in tips.items():
        sel = SELECTS[finger]
        assert tip.parity_errors == mock.injected_parity[sel] > 0
        assert tip.error_replies == mock.injected_error_replies[sel] > 0
        assert tip.fault() is None  # a few percent is noise, not a fault
        # A rejected word keeps the slot's previous good value.
        returned = list(mock.returned_frames[sel])
        last: list[int | None] = [None] * 54
        emitted = 0
        for batch in returned:
            last = [v if v is not None else prev for v, prev in zip(batch, last, strict=True)]
            if all(v is not None for v in last):
                assert got[finger][emitted].values.tolist() == last
                emitted += 1
        assert emitted == len(got[finger])


def test_unplugged_biotac_is_a_fault_of_that_finger_only() -> None:
    mock = MockCheetah(selects_present=(0x01, 0x02))
    tips = _open(mock)
    wait_for(lambda: tips["ring"].fault() is not None)
    assert "ring" in tips["ring"].fault() and "0x04" in tips["ring"].fault()
    assert tips["ring"].poll() == []  # no frame made of invented numbers
    assert tips["thumb"].fault() is None and tips["thumb"].poll()
    for t in tips.values():
        t.close()


def test_adapter_gone_is_a_fault_and_poll_keeps_working() -> None:
    mock = MockCheetah()
    tips = _open(mock, {"thumb": 0x01})
    wait_for(lambda: tips["thumb"].last_receive_time() is not None)
    mock.disconnect()
    wait_for(lambda: tips["thumb"].fault() is not None)
    assert "stopped answering" in tips["thumb"].fault() and "CH_COMMUNICATION_ERROR" in tips["thumb"].fault()
    tips["thumb"].poll()
    tips["thumb"].close()


def test_single_biotac_batch_layout() -> None:
    mock = MockCheetah()
    tips = _open(mock, {"ring": 0x04})
    assert tips["ring"]._bus.batch_length == 54 * 4
    got = _collect(tips, 2)
    assert got["ring"][0].values.tolist() == [resting_signal(4, ch, i) for i, ch in enumerate(SCHEDULE)]


def test_missing_library_says_what_to_install(tmp_path) -> None:
    path = str(tmp_path / "cheetah.so")
    with pytest.raises(DeviceNotFound, match="Cheetah Software API") as info:
        open_biotacs(path, SELECTS, WallClock())
    assert path in str(info.value)
    with pytest.raises(DeviceNotFound, match="Cheetah"):
        CheetahLibrary("")


def test_not_a_cheetah_library(tmp_path) -> None:
    bogus = tmp_path / "cheetah.so"
    bogus.write_bytes(b"not an ELF file")
    with pytest.raises(DeviceNotFound, match="could not be loaded"):
        CheetahLibrary(str(bogus))


@pytest.mark.parametrize(
    "selects",
    [{}, {"pinky": 1}, {"thumb": 3}, {"thumb": 1, "index": 1}],
)
def test_bad_selects_are_refused(selects: dict[str, int]) -> None:
    with pytest.raises(DriverError, match="BioTac selects"):
        open_biotacs("", selects, WallClock(), api=MockCheetah())


def test_no_adapter_or_busy_adapter() -> None:
    with pytest.raises(DeviceNotFound, match="no Cheetah"):
        open_biotacs("", SELECTS, WallClock(), api=MockCheetah(ports=()))
    with pytest.raises(DeviceNotFound, match="in use"):
        open_biotacs("", SELECTS, WallClock(), api=MockCheetah(busy_ports=(0,)))
    with pytest.raises(DeviceNotFound, match="port 3"):
        open_biotacs("", SELECTS, WallClock(), api=MockCheetah(), port=3)


def test_repeated_short_shifts_are_a_fault() -> None:
    class ShortShifts(MockCheetah):
        def ch_spi_batch_shift(self, handle: int, num_bytes: int) -> tuple[int, bytes]:
            count, data = super().ch_spi_batch_shift(handle, num_bytes)
            return (count - 2, data[:-2]) if self.shifts > 2 else (count, data)

    tips = _open(ShortShifts(), {"thumb": 0x01})
    wait_for(lambda: tips["thumb"].fault() is not None)
    assert "bytes" in tips["thumb"].fault()
    assert tips["thumb"].frames_received <= 3
    tips["thumb"].close()
