"""BioTac SP SPI protocol: command bytes, frame schedule, reply word codec."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers.base import BIOTAC_FRAME_CHANNELS
from drivers.hardware import biotac_protocol as bp


def _odd(b: int) -> bool:
    return bin(b).count("1") % 2 == 1


@pytest.mark.parametrize(
    ("channel", "byte"),
    [(bp.PAC, 0x80), (bp.PDC, 0x83), (bp.TAC, 0x85), (bp.TDC, 0x86), (17, 0xA2), (40, 0xD0)],
)
def test_command_bytes_match_the_manual(channel: int, byte: int) -> None:
    assert bp.command_byte(channel) == byte


def test_every_command_has_odd_parity_and_carries_its_channel() -> None:
    for ch in [c for c in range(64) if c != 16]:
        cmd = bp.command_byte(ch)
        assert _odd(cmd)
        assert cmd & 0x80
        assert (cmd >> 1) & 0x3F == ch


def test_streaming_command_is_refused() -> None:
    with pytest.raises(ValueError, match="0xA1"):
        bp.command_byte(16)
    with pytest.raises(ValueError):
        bp.command_byte(64)


def test_frame_schedule_matches_the_base_layout() -> None:
    schedule = bp.frame_schedule()
    assert len(schedule) == len(BIOTAC_FRAME_CHANNELS) == 54
    names = {v: k for k, v in bp.CHANNEL_OF_NAME.items()}
    assert tuple(names[c] for c in schedule) == BIOTAC_FRAME_CHANNELS
    # PAC interleaved: every odd slot, electrodes E1..E24 then PDC, TAC, TDC in the even ones.
    assert all(c == bp.PAC for c in schedule[1::2])
    assert list(schedule[0:48:2]) == list(range(17, 41))
    assert schedule[48:54:2] == (bp.PDC, bp.TAC, bp.TDC)
    commands = bp.frame_commands()
    assert commands[0] == 0xA2 and commands[1] == 0x80 and commands[46] == 0xD0
    assert bp.STREAMING_COMMAND not in commands


def _decode(b0: int, b1: int) -> tuple[bp.WordStatus, int]:
    """One word through the driver's decode (``decode_words``)."""
    values, status = bp.decode_words(np.array([b0]), np.array([b1]))
    return bp.WordStatus(status[0]), int(values[0])


@pytest.mark.parametrize(("value", "word"), [(0, b"\x01\x01"), (2048, b"\x80\x01"), (4095, b"\xfe\xf8")])
def test_word_examples(value: int, word: bytes) -> None:
    assert bp.encode_word(value) == word
    assert _decode(word[0], word[1]) == (bp.WordStatus.OK, value)


def test_round_trip_every_value() -> None:
    words = np.frombuffer(b"".join(bp.encode_word(v) for v in range(4096)), dtype=np.uint8).reshape(-1, 2)
    assert all(_odd(b) for b in words.ravel().tolist())
    values, status = bp.decode_words(words[:, 0], words[:, 1])
    assert np.all(status == bp.WordStatus.OK)
    assert values.tolist() == list(range(4096))


def test_single_bit_flips_fail_parity() -> None:
    w = bp.encode_word(1234)
    for bit in range(8):
        assert _decode(w[0] ^ (1 << bit), w[1]) in ((bp.WordStatus.PARITY, 0), (bp.WordStatus.ERROR_REPLY, 0))
        assert _decode(w[0], w[1] ^ (1 << bit)) == (bp.WordStatus.PARITY, 0)


def test_error_replies_are_recognised() -> None:
    assert _decode(0xA5, 0x45) == (bp.WordStatus.ERROR_REPLY, 0)
    assert _decode(0xA5, 0x3F) == (bp.WordStatus.ERROR_REPLY, 0)
    # An unplugged sensor reads all ones or all zeros: both fail parity.
    assert _decode(0xFF, 0xFF)[0] == bp.WordStatus.PARITY
    assert _decode(0x00, 0x00)[0] == bp.WordStatus.PARITY


@given(st.binary(min_size=0, max_size=200))
def test_any_byte_string_decodes_without_raising(data: bytes) -> None:
    arr = np.frombuffer(data[: len(data) // 2 * 2], dtype=np.uint8).reshape(-1, 2)
    values, status = bp.decode_words(arr[:, 0], arr[:, 1])
    assert values.shape == status.shape == (arr.shape[0],)
    assert np.all(values[status != bp.WordStatus.OK] == 0)
    assert np.all(values <= 4095)
