"""The hardware CLI commands: emulate, devices list/check, calibrate ar10 (against emulators)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace

import pytest

from app.cli import main
from app.commands import devices as devices_cmd
from drivers.emulators.bench_rig import EmulatedHand, start_emulated_hand
from drivers.emulators.maestro_emulator import MaestroEmulator
from drivers.emulators.wts_emulator import WtsEmulator
from drivers.hardware.ar10_calibration import read_calibration


@pytest.fixture
def hand(tmp_path: Path) -> Iterator[EmulatedHand]:
    emulated = start_emulated_hand(tmp_path / "emu")
    yield emulated
    emulated.close()


def _config(tmp_path: Path, hand: EmulatedHand, **ar10: str) -> Path:
    ports = "".join(f"      {f}: {em.path}\n" for f, em in hand.fingertips.items())
    port = ar10.get("port", hand.maestro.path)
    path = tmp_path / "hw.yaml"
    path.write_text(
        "hardware:\n  wts_ft:\n    ports:\n" + ports + "    rate_hz: 100\n"
        f"  ar10:\n    port: {port}\n    calibration_file: {hand.calibration_file}\n"
    )
    return path


def test_emulate_prints_the_device_and_stops(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import signal

    link = tmp_path / "tip"
    handlers = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    assert main(["emulate", "wts", "--link", str(link), "--pattern", "press", "--duration-s", "0.1"]) == 0
    out = capsys.readouterr().out
    assert "/dev/pts/" in out and str(link) in out
    assert not link.exists(), "the link goes away with the emulator"
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == handlers  # given back


def test_emulate_rejects_an_unknown_pattern(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["emulate", "wts", "--pattern", "squeeze", "--duration-s", "0"]) == 2
    assert "unknown pattern 'squeeze'" in capsys.readouterr().err


@pytest.mark.parametrize("device", ["wts", "maestro", "all"])
def test_emulate_names_a_link_it_cannot_write_and_keeps_no_pty_open(
        device: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import os

    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    open_before = len(os.listdir("/proc/self/fd")) if os.path.isdir("/proc/self/fd") else None
    assert main(["emulate", device, "--dir", str(blocker / "emu"), "--no-sawyer", "--duration-s", "0"]) == 2
    err = capsys.readouterr().err
    assert f"cannot write {blocker}" in err and "--dir" in err, err
    if open_before is not None:
        assert len(os.listdir("/proc/self/fd")) == open_before  # the ptys opened before the failure are closed


def test_emulate_all_names_a_rosbridge_port_in_use_and_leaves_nothing_behind(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("websockets")
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        emu = tmp_path / "emu"
        assert main(["emulate", "all", "--dir", str(emu), "--rosbridge-port", str(port), "--duration-s", "0"]) == 2
    err = capsys.readouterr().err
    assert f"rosbridge port 127.0.0.1:{port}" in err and "--rosbridge-port 0" in err, err
    assert not any(emu.glob("wts_*")) and not (emu / "maestro").exists()  # the ptys already opened are closed


def test_devices_check_reports_each_device(tmp_path: Path, hand: EmulatedHand,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["devices", "check", str(_config(tmp_path, hand))]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[:2] for line in lines] == [
        ["ok", "wts_ft.thumb"], ["ok", "wts_ft.index"], ["ok", "wts_ft.ring"], ["ok", "ar10"],
    ]
    assert "tag 'index'" in lines[1] and "calibration" in lines[3]


def test_devices_check_reads_a_task_file_through_its_includes(
    tmp_path: Path, hand: EmulatedHand, capsys: pytest.CaptureFixture[str]
) -> None:
    from tests.conftest import VALID_TASK, write_task

    hardware = _config(tmp_path, hand)
    task = write_task(tmp_path, VALID_TASK)
    text = task.read_text().replace("include:\n", f"include:\n  - {hardware}\n", 1)
    task.write_text(text)
    assert main(["devices", "check", str(task)]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 4
    plain = write_task(tmp_path, VALID_TASK, name="plain.yaml")
    assert main(["devices", "check", str(plain)]) == 2
    assert "no hardware: section" in capsys.readouterr().err


def test_devices_check_names_a_missing_port(tmp_path: Path, hand: EmulatedHand,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["devices", "check", str(_config(tmp_path, hand, port="/dev/ttyACM-absent"))]) == 3
    lines = capsys.readouterr().out.splitlines()
    (ar10,) = [line for line in lines if "ar10" in line]
    assert ar10.startswith("FAIL") and "/dev/ttyACM-absent" in ar10 and "devices list" in ar10
    assert sum(line.startswith("ok") for line in lines) == 3


def test_devices_check_names_file_and_line_of_a_bad_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "hw.yaml"
    path.write_text("hardware:\n  ar10:\n    port: /dev/x\n    calibration_file: c\n    sped: 3\n")
    assert main(["devices", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:5" in err and "hardware.ar10.sped" in err


def test_devices_list_guesses_maestro_and_wts(monkeypatch: pytest.MonkeyPatch,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    tip = WtsEmulator()
    try:
        ports = [
            SimpleNamespace(device="/dev/ttyACM0", vid=0x1FFB, pid=0x008C, location="1-1:1.0",
                            description="Pololu Mini Maestro 24-Channel USB Servo Controller"),
            SimpleNamespace(device=tip.device_path, vid=0x0483, pid=0x5740, location=None, description="WTS"),
            SimpleNamespace(device="/dev/ttyS0", vid=None, pid=None, location=None, description="n/a"),
        ]
        monkeypatch.setattr(devices_cmd.list_ports, "comports", lambda: ports)
        assert main(["devices", "list"]) == 0
    finally:
        tip.close()
    out = capsys.readouterr().out
    assert "1FFB:008C  Pololu Maestro (command port)" in out
    assert "0483:5740  WTS-FT (WTS0408-34)" in out
    assert "/dev/ttyS0" in out and "unknown" in out


def _calibrate(em: MaestroEmulator, out: Path, *extra: str) -> int:
    try:
        return main(["calibrate", "ar10", "--port", em.device_path, "--out", str(out),
                     "--speed", "0", "--acceleration", "0", "--settle-s", "0", *extra])
    finally:
        em.close()


def test_calibrate_writes_the_file(tmp_path: Path) -> None:
    em = MaestroEmulator(seed=4)
    out = tmp_path / "cal" / "ar10.txt"
    assert _calibrate(em, out) == 0
    calibration = read_calibration(out)
    assert calibration.joints[8].slope == pytest.approx(em.calibration[8][1], abs=0.2)


def test_recalibrating_some_joints_keeps_the_others(tmp_path: Path) -> None:
    out = tmp_path / "ar10.txt"
    out.write_text("".join(f"{j} 8000 -6.0\n" for j in (0, 1, 4, 5, 8, 9)))
    em = MaestroEmulator(seed=5)
    assert _calibrate(em, out, "--joints", "8") == 0
    calibration = read_calibration(out)
    assert calibration.joints[0].intercept == 8000
    assert calibration.joints[8].slope == pytest.approx(em.calibration[8][1], abs=0.2)


def test_calibrate_refuses_to_write_a_dead_channel(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ar10.txt"
    assert _calibrate(MaestroEmulator(dead_feedback=[5], seed=4), out) == 3
    assert not out.exists()
    assert "joint 5 (ring_distal)" in capsys.readouterr().err


def test_devices_check_gives_the_sawyer_driver_the_library_limits(tmp_path: Path) -> None:
    config = tmp_path / "hw.yaml"
    config.write_text("hardware:\n  sawyer: {rosbridge_host: robot}\n")
    arm = devices_cmd.arm_section(config)
    assert len(arm.max_speed_rad_s) == 7 and arm.joints == [f"right_j{i}" for i in range(7)]
    assert arm.limits_rad.of("right_j1") == (-3.8095, 2.2736)
