"""BioTac frame decode throughput against what three BioTacs on one Cheetah need.

One command: ``python bench/bench_biotac_decode.py``. It builds batches of
the exact bytes a 3-BioTac shift returns (with 1 % parity errors), then
times the driver's own per-batch path (reshape, vectorised word decode per
finger, ingest into the fingertip's frame queue, polling) and, as the
in-run baseline, a plain per-word Python decode of the same bytes. It
prints frames/s and words/s as ratios against the need:
3 × 4400/54 ≈ 244 frames/s and 3 × 4400 = 13 200 words/s.
"""

from __future__ import annotations

import time

import numpy as np

from drivers.base import BIOTAC_FRAME_CHANNELS
from drivers.hardware.biotac import BioTacFingertip, decode_batch
from drivers.hardware.biotac_protocol import ERROR_REPLY_PREFIX, ODD_PARITY_OK, WordStatus, encode_word

N_TIPS = 3
SAMPLE_RATE_HZ = 4400.0
NEED_FRAMES_PER_S = N_TIPS * SAMPLE_RATE_HZ / len(BIOTAC_FRAME_CHANNELS)
NEED_WORDS_PER_S = N_TIPS * SAMPLE_RATE_HZ


class _NoBus:
    def fault(self) -> None:
        return None

    def release(self) -> None:
        pass


def make_batches(n_batches: int, seed: int = 0) -> list[bytes]:
    """Shift results of a 3-BioTac frame: per sample 2 command-echo bytes, then 2 bytes per tip."""
    rng = np.random.default_rng(seed)
    width = 2 + 2 * N_TIPS
    out = []
    for _ in range(n_batches):
        buf = bytearray(b"\xff" * (len(BIOTAC_FRAME_CHANNELS) * width))
        for i in range(len(BIOTAC_FRAME_CHANNELS)):
            for k in range(N_TIPS):
                w = bytearray(encode_word(int(rng.integers(0, 4096))))
                if rng.random() < 0.01:
                    w[1] ^= 0x01  # a parity error
                buf[i * width + 2 + 2 * k : i * width + 4 + 2 * k] = w
        out.append(bytes(buf))
    return out


def driver_path(batches: list[bytes]) -> float:
    """Seconds to decode and queue every batch through the driver's code."""
    tips = [BioTacFingertip(_NoBus(), f"tip{k}", 1 << k, queue_frames=4096) for k in range(N_TIPS)]  # type: ignore[arg-type]
    t0 = time.perf_counter()
    for j, data in enumerate(batches):
        values, status = decode_batch(data, N_TIPS)
        for k, tip in enumerate(tips):
            tip._ingest(values[:, k], status[:, k], float(j), float(j))
        if j % 8 == 0:
            for tip in tips:
                tip.poll()
    return time.perf_counter() - t0


def _decode_word(b0: int, b1: int) -> tuple[WordStatus, int]:
    """One reply word decoded in plain Python (the baseline): (status, value or error code)."""
    b0 &= 0xFF
    b1 &= 0xFF
    if b0 == ERROR_REPLY_PREFIX:
        return WordStatus.ERROR_REPLY, b1
    if not (ODD_PARITY_OK[b0] and ODD_PARITY_OK[b1]):
        return WordStatus.PARITY, 0
    return WordStatus.OK, (b0 >> 1) * 32 + (b1 >> 3)


def scalar_baseline(batches: list[bytes]) -> float:
    """Seconds for a plain per-word Python decode of the same bytes (no queueing)."""
    width = 2 + 2 * N_TIPS
    t0 = time.perf_counter()
    for data in batches:
        for i in range(len(BIOTAC_FRAME_CHANNELS)):
            base = i * width
            for k in range(N_TIPS):
                _decode_word(data[base + 2 + 2 * k], data[base + 3 + 2 * k])
    return time.perf_counter() - t0


def main() -> None:
    batches = make_batches(600)
    driver_path(batches[:50])  # warm up
    t_driver = min(driver_path(batches) for _ in range(3))
    t_scalar = min(scalar_baseline(batches) for _ in range(3))
    frames = len(batches) * N_TIPS
    words = frames * len(BIOTAC_FRAME_CHANNELS)
    fps, wps = frames / t_driver, words / t_driver
    print(f"driver decode: {fps:,.0f} frames/s, {wps:,.0f} words/s ({len(batches)} batches of {N_TIPS} tips)")
    print(f"need (3 BioTacs at 4.4 kHz): {NEED_FRAMES_PER_S:,.1f} frames/s, {NEED_WORDS_PER_S:,.0f} words/s")
    print(f"ratio frames/s vs need: {fps / NEED_FRAMES_PER_S:,.1f}x")
    print(f"ratio words/s vs need:  {wps / NEED_WORDS_PER_S:,.1f}x")
    print(f"ratio vs per-word Python decode (same run): {t_scalar / t_driver:,.1f}x")
    print(f"CPU share of one core at the need: {NEED_FRAMES_PER_S / fps:.2%}")


if __name__ == "__main__":
    main()
