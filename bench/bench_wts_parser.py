"""WTS-FT parser throughput against what three fingertips at 400 frames/s need.

Parses (CRC check included) and decodes a stream of periodic frames, fed in
USB-sized chunks with a corrupted frame and some junk every 100 frames, and
prints frames/s, the ratio to the need (3 × 400 = 1,200 frames/s) and to the
goal of 50,000 frames/s.

    python bench/bench_wts_parser.py
"""

from __future__ import annotations

import time

import numpy as np

from drivers.hardware import wts_protocol as wp

NEED_FPS = 3 * 400
GOAL_FPS = 50_000
FRAMES = 20_000
CHUNK = 512


def make_stream(n: int, seed: int = 0) -> bytes:
    rng = np.random.default_rng(seed)
    parts = []
    for i in range(n):
        packet = wp.encode_packet(wp.CMD_FRAME, wp.encode_frame_payload(i, rng.integers(0, 4096, 32)))
        if i % 100 == 50:
            packet = packet[:-1] + bytes((packet[-1] ^ 1,))
            parts.append(b"\x00junk\xaa")
        parts.append(packet)
    return b"".join(parts)


def run(stream: bytes) -> tuple[int, float]:
    parser = wp.WtsParser()
    t0 = time.perf_counter()
    frames = 0
    for i in range(0, len(stream), CHUNK):
        for packet in parser.feed(stream[i : i + CHUNK]):
            wp.decode_frame(packet)
            frames += 1
    return frames, time.perf_counter() - t0


def main() -> None:
    stream = make_stream(FRAMES)
    frames, elapsed = min((run(stream) for _ in range(3)), key=lambda r: r[1])
    fps = frames / elapsed
    print(f"parsed and decoded {frames} frames in {elapsed * 1000:.1f} ms: {fps:,.0f} frames/s")
    print(f"need (3 sensors x 400 fps = {NEED_FPS} frames/s): ratio {fps / NEED_FPS:.1f}")
    verdict = "met" if fps >= GOAL_FPS else "NOT met"
    print(f"goal ({GOAL_FPS:,} frames/s): ratio {fps / GOAL_FPS:.2f} -> {verdict}")


if __name__ == "__main__":
    main()
