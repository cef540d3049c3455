"""AR10 feedback calibration: the published procedure on the emulator, sanity checks, the file."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from drivers.base import AR10_JOINT_IDS
from drivers.emulators.maestro_emulator import MaestroEmulator
from drivers.hardware.ar10_calibration import (
    CALIBRATION_TARGETS,
    Ar10Calibration,
    CalibrationError,
    JointFit,
    fit_joint,
    fit_problem,
    read_calibration,
    run_calibration,
    write_calibration,
)
from drivers.hardware.maestro_link import MaestroLink


def _calibrate(em: MaestroEmulator):  # noqa: ANN202
    link = MaestroLink(em.device_path)
    try:
        return run_calibration(link, speed=0, acceleration=0, settle_s=0.0)
    finally:
        link.close()


@pytest.fixture
def emulator() -> Iterator[MaestroEmulator]:
    em = MaestroEmulator(noise_raw=2.0, seed=7)
    yield em
    em.close()


def test_calibration_recovers_the_emulated_fit(emulator: MaestroEmulator) -> None:
    run = _calibrate(emulator)
    assert run.targets == (4500, 5000, 5500, 6000, 6500, 7000, 7500) == CALIBRATION_TARGETS
    assert run.problems == {}
    for j in AR10_JOINT_IDS:
        true_intercept, true_slope = emulator.calibration[j]
        fit = run.fits[j]
        assert fit.slope == pytest.approx(true_slope, abs=0.2)
        assert fit.intercept == pytest.approx(true_intercept, abs=80)
        assert fit.residual < 50
        assert len(run.raw[j]) == 7
        assert run.raw[j] == sorted(run.raw[j], reverse=True)  # more open = less raw


def test_a_dead_feedback_channel_is_detected() -> None:
    em = MaestroEmulator(dead_feedback=[8], seed=1)
    try:
        run = _calibrate(em)
    finally:
        em.close()
    assert set(run.problems) == {8}
    assert "dead" in run.problems[8]
    assert 8 not in run.calibration().joints
    assert 0 in run.calibration().joints


def test_a_reversed_channel_is_detected() -> None:
    calibration = {j: (8250.0, -6.3) for j in range(10)}
    calibration[4] = (3000.0, 6.3)  # feedback rises as the finger opens: miswired
    em = MaestroEmulator(calibration=calibration, seed=2)
    try:
        run = _calibrate(em)
    finally:
        em.close()
    assert set(run.problems) == {4}
    assert "slope" in run.problems[4]


def test_a_joint_that_does_not_follow_has_a_large_residual() -> None:
    targets = list(CALIBRATION_TARGETS)
    raw = [(t - 8250) / -6.3 for t in targets]
    # A linkage that slips back and forth by 60 counts (~380 units) around the line.
    noisy = fit_joint(targets, [r + (60 if i % 2 else -60) for i, r in enumerate(raw)])
    assert -8 < noisy.slope < -5
    assert fit_problem(fit_joint(targets, raw)) is None
    problem = fit_problem(noisy)
    assert problem is not None and "residual" in problem


def test_file_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "ar10.txt"
    fits = {j: JointFit(8200.0 + j, -6.3 - j / 100) for j in AR10_JOINT_IDS}
    write_calibration(path, Ar10Calibration(fits))
    read = read_calibration(path)
    for j in AR10_JOINT_IDS:
        assert read.joints[j].intercept == pytest.approx(fits[j].intercept)
        assert read.joints[j].slope == pytest.approx(fits[j].slope)
    np.testing.assert_allclose(read.to_units([0, 1], [100, 200]), [8200 - 630, 8201 - 6.31 * 200])


GOOD = "".join(f"{j} 8250 -6.3\n" for j in AR10_JOINT_IDS)


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        ("# header\n0 8250\n", 2, "expected 'joint intercept slope'"),
        ("0 8250 steep\n", 1, "is not"),
        ("12 8250 -6.3\n", 1, "outside 0..9"),
        (GOOD + "0 8000 -6\n", 7, "listed twice"),
        ("0 8250 0\n", 1, "non-zero"),
    ],
)
def test_bad_lines_name_file_and_line(tmp_path: Path, text: str, line: int, message: str) -> None:
    path = tmp_path / "cal.txt"
    path.write_text(text)
    with pytest.raises(CalibrationError, match=f"{path}:{line}: .*{message}"):
        read_calibration(path)


def test_a_binary_file_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "cal.txt"
    path.write_bytes(b"0 8250 -6.3\n1 8250 -6.3\n\xff\xfe junk\n")
    with pytest.raises(CalibrationError, match=f"{path}:3: not a text file .*0xff"):
        read_calibration(path)


def test_missing_joints_and_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "cal.txt"
    path.write_text("0 8250 -6.3  # thumb proximal only\n")
    with pytest.raises(CalibrationError, match=r"no calibration for joint\(s\) \[1, 8, 9, 4, 5\]"):
        read_calibration(path)
    with pytest.raises(CalibrationError, match="calibrate ar10"):
        read_calibration(tmp_path / "absent.txt")
