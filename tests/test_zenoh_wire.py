"""A served fingertip's frames on the wire: the fixed-layout FingertipFrame encoder (``graspapp serve``)
and decoder (the workstation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.recording import messages as m
from app.recording.cdr import compile_encoder
from drivers.replay.format import FINGERTIP_FRAME_TYPE
from drivers.zenoh.wire import decode_fingertip_frame, decoder, encode_fingertip_frame

ENCODE = compile_encoder(m.FINGERTIP_FRAME, m.SCHEMAS[m.FINGERTIP_FRAME])


def frame_bytes(finger: str, kind: str, values: np.ndarray, device_time_s: float, tick: int = 7,
                stamp_ns: int = 1_766_000_000_000_000_123) -> bytes:
    """A FingertipFrame as the recordings' encoder writes it."""
    return bytes(ENCODE({"header": {"stamp": {"sec": stamp_ns // 10**9, "nanosec": stamp_ns % 10**9},
                                    "frame_id": finger},
                         "finger": finger, "sensor_type": kind, "tick": tick, "values": values,
                         "device_time_s": device_time_s, "receive_time_s": 2.5}))


# Strings of every length modulo 4 and value counts of both parities move every later field's alignment.
@pytest.mark.parametrize("finger", ["a", "ab", "abc", "ring", "thumb", "index"])
@pytest.mark.parametrize(("kind", "count"), [("wts_ft", 32), ("biotac_sp", 54), ("x", 0), ("xyz", 1), ("abcd", 3)])
def test_the_fixed_layout_reads_what_the_generic_decoder_reads(finger: str, kind: str, count: int) -> None:
    values = (np.arange(count, dtype=np.uint16) * 127 + 5) % 4096
    payload = frame_bytes(finger, kind, values, 1234.5678)
    generic = decoder(FINGERTIP_FRAME_TYPE)(payload)
    got_kind, got_values, got_time = decode_fingertip_frame(payload)
    assert got_kind == generic.sensor_type == kind
    assert got_values.dtype == np.uint16
    assert np.array_equal(got_values, np.asarray(generic.values, dtype=np.uint16))
    assert np.array_equal(got_values, values)
    assert math.isclose(got_time, generic.device_time_s, rel_tol=1e-12)
    assert math.isclose(got_time, 1234.5678, rel_tol=1e-12)


@pytest.mark.parametrize("finger", ["a", "ab", "abc", "ring", "thumb", "index"])
@pytest.mark.parametrize(("kind", "count"), [("wts_ft", 32), ("biotac_sp", 54), ("x", 0), ("xyz", 1), ("abcd", 3)])
def test_the_fixed_layout_writes_the_recordings_bytes(finger: str, kind: str, count: int) -> None:
    values = (np.arange(count, dtype=np.uint16) * 131 + 1) % 4096
    stamp_ns = 1_766_123_456_987_654_321
    # Bytes compared exactly across the two encoders: both only pack the same float64s and integers
    # (no arithmetic on the floats), so no CPU can round them differently.
    assert encode_fingertip_frame(stamp_ns, finger, kind, values, 12.75, 2.5) == frame_bytes(
        finger, kind, values, 12.75, tick=0, stamp_ns=stamp_ns)
    # Integer counts of another dtype are written as uint16, the same bytes.
    assert encode_fingertip_frame(stamp_ns, finger, kind, values.astype(np.int64), 12.75, 2.5) == frame_bytes(
        finger, kind, values, 12.75, tick=0, stamp_ns=stamp_ns)


@pytest.mark.parametrize("values", [np.array([1, -1]), np.array([0, 65536]), np.array([0.5, 1.0])])
def test_values_that_are_not_uint16_counts_are_a_value_error(values: np.ndarray) -> None:
    with pytest.raises(ValueError, match="uint16 counts"):
        encode_fingertip_frame(1, "thumb", "wts_ft", values, 0.0, 0.0)


def test_the_values_do_not_share_the_payloads_memory() -> None:
    payload = bytearray(frame_bytes("thumb", "wts_ft", np.full(32, 9, dtype=np.uint16), 1.0))
    _, values, _ = decode_fingertip_frame(payload)
    payload[:] = bytes(len(payload))  # a sample's buffer reused: the queued frame must not change
    assert np.array_equal(values, np.full(32, 9))


def test_a_payload_that_is_not_a_whole_frame_is_a_value_error_saying_why() -> None:
    payload = frame_bytes("thumb", "wts_ft", np.arange(32, dtype=np.uint16), 1.0)
    for end in range(len(payload)):
        with pytest.raises(ValueError, match="CDR|truncated|does not fit|announced"):
            decode_fingertip_frame(payload[:end])
    with pytest.raises(ValueError, match="little-endian CDR"):
        decode_fingertip_frame(b"\x01\x00\x00\x00" + payload[4:])
