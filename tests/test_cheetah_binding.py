"""The ctypes Cheetah binding against a tiny stand-in shared library compiled for the test.

The stand-in exports the same symbols as Total Phase's library (``c_ch_*``,
``ch_c_version``) with trivial behaviour, so the test checks what the mock
cannot: argument types, buffer marshalling and return values across the C
boundary. Skipped when no C compiler is available.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from drivers.errors import DeviceNotFound
from drivers.hardware import cheetah as ch

FAKE_SOURCE = r"""
#include <stdint.h>
static uint8_t queue[4096];
static int queued = 0;
static int last_config[5];
uint32_t ch_c_version(void) { return ((uint32_t)API_REQUIRED << 16) | 0x0306u; }
int c_ch_find_devices(int n, uint16_t *devices) {
    if (n > 0) devices[0] = 0;
    if (n > 1) devices[1] = 0x8001;
    return 2;
}
int c_ch_open(int port) { return port == 0 ? 7 : -8; }
int c_ch_close(int h) { return h == 7 ? 0 : -10; }
int c_ch_spi_configure(int h, int pol, int phase, int order, uint8_t ss) {
    last_config[0] = h; last_config[1] = pol; last_config[2] = phase;
    last_config[3] = order; last_config[4] = ss;
    return 0;
}
int fake_last_config(int i) { return last_config[i]; }
int c_ch_target_power(int h, uint8_t flag) { return flag; }
int c_ch_spi_bitrate(int h, int khz) { return khz > 8000 ? 8000 : khz; }
int c_ch_spi_queue_clear(int h) { queued = 0; return 0; }
int c_ch_spi_queue_oe(int h, uint8_t oe) { return 0; }
int c_ch_spi_queue_ss(int h, uint8_t ss) { return 0; }
int c_ch_spi_queue_array(int h, int n, const uint8_t *data) {
    for (int i = 0; i < n && queued < 4096; i++) queue[queued++] = data[i];
    return n;
}
int c_ch_spi_queue_delay_ns(int h, int ns) { return ns - ns % 100; }
int c_ch_spi_batch_length(int h) { return queued; }
#ifndef LEAVE_OUT_SHIFT
int c_ch_spi_batch_shift(int h, int n, uint8_t *in) {
    int m = n < queued ? n : queued;
    for (int i = 0; i < m; i++) in[i] = queue[i] ^ 0xFF;
    return m;
}
#endif
"""


def _build(tmp_path: Path, name: str, *defines: str) -> str:
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler to build the stand-in library")
    src = tmp_path / "fake_cheetah.c"
    src.write_text(FAKE_SOURCE)
    out = tmp_path / name
    cmd = [compiler, "-shared", "-fPIC", "-O0", "-o", str(out), str(src), *[f"-D{d}" for d in defines]]
    subprocess.run(cmd, check=True, capture_output=True, timeout=60)
    return str(out)


def test_binding_marshals_calls_and_buffers(tmp_path: Path) -> None:
    lib = ch.CheetahLibrary(_build(tmp_path, "cheetah.so", "API_REQUIRED=0x0300"))
    assert lib.ch_find_devices(16) == (2, [0, 0x8001])
    assert lib.ch_find_devices(1) == (2, [0])
    handle = lib.ch_open(0)
    assert handle == 7
    assert lib.ch_open(3) == ch.CH_UNABLE_TO_OPEN
    assert lib.ch_spi_configure(handle, 0, 1, 0, 0x05) == 0
    assert [lib._lib.fake_last_config(i) for i in range(5)] == [7, 0, 1, 0, 5]
    assert lib.ch_target_power(handle, ch.CH_TARGET_POWER_ON) == 1
    assert lib.ch_spi_bitrate(handle, 4400) == 4400
    assert lib.ch_spi_bitrate(handle, 10_000) == 8000
    assert lib.ch_spi_queue_clear(handle) == 0
    assert lib.ch_spi_queue_array(handle, bytes([0xA2, 0x00, 0x12])) == 3
    assert lib.ch_spi_queue_delay_ns(handle, 50_050) == 50_000
    assert lib.ch_spi_batch_length(handle) == 3
    assert lib.ch_spi_batch_shift(handle, 3) == (3, bytes([0x5D, 0xFF, 0xED]))
    assert lib.ch_spi_batch_shift(handle, 2) == (2, bytes([0x5D, 0xFF]))
    assert lib.ch_close(handle) == 0


def test_library_requiring_a_newer_api_is_refused(tmp_path: Path) -> None:
    with pytest.raises(DeviceNotFound, match="requires API v4.00"):
        ch.CheetahLibrary(_build(tmp_path, "cheetah.so", "API_REQUIRED=0x0400"))


def test_library_missing_a_function_is_refused(tmp_path: Path) -> None:
    with pytest.raises(DeviceNotFound, match="c_ch_spi_batch_shift"):
        ch.CheetahLibrary(_build(tmp_path, "cheetah.so", "API_REQUIRED=0x0300", "LEAVE_OUT_SHIFT"))


def test_check_names_the_status() -> None:
    assert ch.check(5, "ch_spi_bitrate") == 5
    with pytest.raises(ch.DeviceFault, match="CH_COMMUNICATION_ERROR"):
        ch.check(ch.CH_COMMUNICATION_ERROR, "ch_spi_batch_shift")
