"""BioTac SP SPI protocol: command bytes, the default frame schedule, reply words.

Pure functions only (no I/O), from the facts in docs/devices.md:

- a sampling command is one byte ``1 S S S S S S P``: ``0x80 | channel << 1``
  with odd parity in bit 0; 0xA1 must never be sent (it starts a streaming
  mode the driver does not speak);
- a reply word is two bytes, each with odd parity in bit 0, holding a 12-bit
  count: ``value = (b0 >> 1) * 32 + (b1 >> 3)``;
- error replies start with 0xA5 (``A5 45`` parity error, ``A5 3F`` unknown
  command). 0xA5 itself has even parity, so it can never start a valid word.

Decoders never raise on bad bytes: they return a status the caller counts.
"""

from __future__ import annotations

import enum

import numpy as np

from drivers.base import BIOTAC_FRAME_CHANNELS

PAC, PDC, TAC, TDC = 0, 1, 2, 3
"""Channel numbers of the pressure (AC, DC) and temperature (AC, DC) transducers."""
ELECTRODE_FIRST_CHANNEL = 17
"""E1 is channel 17, E24 channel 40."""
N_ELECTRODES = 24
STREAMING_COMMAND = 0xA1
"""The one command byte the driver must never send."""
ERROR_REPLY_PREFIX = 0xA5
ERROR_CODE_PARITY = 0x45
ERROR_CODE_UNKNOWN_COMMAND = 0x3F
MAX_VALUE = 4095

CHANNEL_OF_NAME: dict[str, int] = {
    "PAC": PAC,
    "PDC": PDC,
    "TAC": TAC,
    "TDC": TDC,
    **{f"E{i}": ELECTRODE_FIRST_CHANNEL + i - 1 for i in range(1, N_ELECTRODES + 1)},
}
"""SPI channel number of every named transducer."""

# Odd parity lookup: ODD_PARITY_OK[b] is True when byte b has an odd number of set bits.
ODD_PARITY_OK: np.ndarray = np.array([bin(b).count("1") % 2 == 1 for b in range(256)], dtype=bool)


class WordStatus(enum.IntEnum):
    """Outcome of decoding one reply word."""

    OK = 0
    PARITY = 1
    """A byte failed its odd-parity check (noise, unplugged sensor reading 00/FF)."""
    ERROR_REPLY = 2
    """The BioTac answered ``A5 xx``: it rejected the command (parity, unknown command …)."""


def with_odd_parity(seven_bits_shifted: int) -> int:
    """Set bit 0 of a byte whose bits 7..1 carry data, so the byte has odd parity."""
    b = seven_bits_shifted & 0xFE
    return b | (0 if ODD_PARITY_OK[b] else 1)


def command_byte(channel: int) -> int:
    """Sampling command byte for SPI channel ``channel`` (0..63).

    Raises ValueError for channels outside 0..63 and for the one channel whose
    command is the forbidden streaming byte 0xA1.
    """
    if not 0 <= channel <= 63:
        raise ValueError(f"BioTac channel {channel} out of range 0..63")
    cmd = with_odd_parity(0x80 | (channel << 1))
    if cmd == STREAMING_COMMAND:
        raise ValueError(f"BioTac channel {channel} maps to 0xA1, which starts streaming mode; refused")
    return cmd


def frame_schedule() -> tuple[int, ...]:
    """SPI channels of the 54 samples of the default frame, in ``BIOTAC_FRAME_CHANNELS`` order."""
    return tuple(CHANNEL_OF_NAME[name] for name in BIOTAC_FRAME_CHANNELS)


def frame_commands() -> bytes:
    """Command bytes of the 54 samples of the default frame."""
    return bytes(command_byte(ch) for ch in frame_schedule())


def encode_word(value: int) -> bytes:
    """The two reply bytes carrying a 12-bit ``value`` (clipped to 0..4095), parity set."""
    v = min(max(int(value), 0), MAX_VALUE)
    return bytes((with_odd_parity((v >> 5) << 1), with_odd_parity((v & 0x1F) << 3)))


def decode_words(b0: np.ndarray, b1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Decode reply words from arrays of their first and second bytes (any shape).

    Returns (values uint16, status uint8 of ``WordStatus``); values are 0 where
    the status is not OK.
    """
    b0 = np.asarray(b0, dtype=np.uint8)
    b1 = np.asarray(b1, dtype=np.uint8)
    status = np.where(ODD_PARITY_OK[b0] & ODD_PARITY_OK[b1], WordStatus.OK, WordStatus.PARITY).astype(np.uint8)
    status[b0 == ERROR_REPLY_PREFIX] = WordStatus.ERROR_REPLY
    values = ((b0.astype(np.uint16) >> 1) * 32 + (b1.astype(np.uint16) >> 3)).astype(np.uint16)
    values[status != WordStatus.OK] = 0
    return values, status
