"""AR10 feedback calibration: raw potentiometer counts → Maestro units, per joint.

The published procedure: for targets 4500, 5000 … 7500 move the joint, wait
until it stops, read the raw feedback (0..1023); fit
``target = intercept + slope · raw`` by least squares. Typical fits have
slope ≈ −6.3 and intercept ≈ 8250 (raw ≈ 40 open … 640 closed), with
residuals around 100 units. A dead or miswired channel gives a fit that makes
no sense, and is reported instead of stored.

File format, one line per joint, ``#`` comments allowed::

    # joint intercept slope
    0 8251.3 -6.31
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drivers.base import AR10_JOINT_IDS, AR10_SLOPE_RANGE, MAESTRO_MAX, MAESTRO_MIN
from drivers.errors import DeviceFault, DriverError
from drivers.hardware import maestro_protocol as mp
from drivers.hardware.maestro_link import MaestroLink

CALIBRATION_TARGETS: tuple[int, ...] = tuple(range(4500, 7501, 500))
SERVO_OFFSET = 10
AR10_JOINT_COUNT = 10
"""Joint j is driven on servo channel j + 10; its feedback is analog input j."""

MIN_RAW_SPAN = 100
"""Raw counts a working potentiometer spans over the calibration targets (typically ≈ 480)."""
MAX_RESIDUAL = 300.0
"""Largest RMS residual (Maestro units) accepted; ~100 is normal."""


class CalibrationError(DriverError):
    """A calibration file is unreadable or incomplete; the message names file:line."""


@dataclass(frozen=True, slots=True)
class JointFit:
    """``target = intercept + slope · raw`` for one joint; ``residual`` is the RMS error (units)."""

    intercept: float
    slope: float
    residual: float = 0.0
    raw_span: float = 0.0

    def to_units(self, raw: float | np.ndarray) -> float | np.ndarray:
        return self.intercept + self.slope * raw


@dataclass(frozen=True)
class Ar10Calibration:
    """Fits of the AR10 joints (ids 0..9) that were calibrated."""

    joints: dict[int, JointFit]

    def to_units(self, joint_ids: Sequence[int], raw: Sequence[int]) -> np.ndarray:
        """Maestro units of joints ``joint_ids`` from their raw feedback."""
        fits = [self.joints[j] for j in joint_ids]
        return np.array([f.to_units(r) for f, r in zip(fits, raw, strict=True)], dtype=float)

    def missing(self, joint_ids: Sequence[int] = AR10_JOINT_IDS) -> list[int]:
        return [j for j in joint_ids if j not in self.joints]


def fit_joint(targets: Sequence[float], raw: Sequence[float]) -> JointFit:
    """Least-squares fit of target against raw feedback."""
    x = np.asarray(raw, dtype=float)
    y = np.asarray(targets, dtype=float)
    span = float(x.max() - x.min()) if len(x) else 0.0
    if len(x) < 2 or span == 0:
        return JointFit(float(y.mean()) if len(y) else 0.0, 0.0, float("inf"), span)
    slope, intercept = np.polyfit(x, y, 1)
    residual = float(np.sqrt(np.mean((intercept + slope * x - y) ** 2)))
    return JointFit(float(intercept), float(slope), residual, span)


def fit_problem(fit: JointFit) -> str | None:
    """Why ``fit`` cannot be a working joint, or None if it looks sane."""
    if fit.raw_span < MIN_RAW_SPAN:
        return (f"feedback moved only {fit.raw_span:.0f} raw counts over the whole range "
                f"(expected about 480): dead or disconnected potentiometer")
    if not AR10_SLOPE_RANGE[0] <= fit.slope <= AR10_SLOPE_RANGE[1]:
        lo, hi = AR10_SLOPE_RANGE
        return (f"slope {fit.slope:.2f} is far from the typical -6.3 (allowed {lo}..{hi}): "
                "wrong channel, reversed wiring or a slipping linkage")
    if fit.residual > MAX_RESIDUAL:
        return (f"residual {fit.residual:.0f} units exceeds {MAX_RESIDUAL:.0f}: "
                "the joint does not follow its target")
    return None


@dataclass(frozen=True)
class CalibrationRun:
    """The samples and fits of one calibration; ``problems`` names each bad joint."""

    targets: tuple[int, ...]
    raw: dict[int, list[int]]
    fits: dict[int, JointFit]
    problems: dict[int, str]

    def calibration(self) -> Ar10Calibration:
        """The good fits only."""
        return Ar10Calibration({j: f for j, f in self.fits.items() if j not in self.problems})


def run_calibration(
    link: MaestroLink,
    joints: Sequence[int] = AR10_JOINT_IDS,
    targets: Sequence[int] = CALIBRATION_TARGETS,
    speed: int = 20,
    acceleration: int = 10,
    settle_s: float = 0.5,
    move_timeout_s: float = 10.0,
    sleep: Callable[[float], None] = time.sleep,
) -> CalibrationRun:
    """The published procedure on ``joints`` (moved together, to save time).

    ``settle_s`` waits after the Maestro reports the pulses stopped, because
    the linear actuators lag their commanded pulse.
    """
    channels = [j + SERVO_OFFSET for j in joints]
    for ch in channels:
        link.send(mp.set_speed(ch, speed) + mp.set_acceleration(ch, acceleration))
    raw: dict[int, list[int]] = {j: [] for j in joints}
    for target in targets:
        if not MAESTRO_MIN <= target <= MAESTRO_MAX:
            raise ValueError(f"calibration target {target} is outside {MAESTRO_MIN}..{MAESTRO_MAX}")
        for ch in channels:
            link.send(mp.set_target(ch, target))
        deadline = time.monotonic() + move_timeout_s
        while link.moving():
            if time.monotonic() > deadline:
                raise DeviceFault(
                    f"{link.what}: joints still moving {move_timeout_s} s after target {target}"
                )
            sleep(0.02)
        sleep(settle_s)
        for j, value in zip(joints, link.positions(list(joints)), strict=True):
            raw[j].append(value)
    fits = {j: fit_joint(targets, raw[j]) for j in joints}
    problems = {j: p for j, f in fits.items() if (p := fit_problem(f)) is not None}
    return CalibrationRun(tuple(targets), raw, fits, problems)


def write_calibration(path: str | Path, calibration: Ar10Calibration) -> None:
    lines = ["# AR10 feedback calibration: target = intercept + slope * raw", "# joint intercept slope"]
    lines += [f"{j} {f.intercept:.3f} {f.slope:.5f}" for j, f in sorted(calibration.joints.items())]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def read_calibration(path: str | Path, required: Sequence[int] = AR10_JOINT_IDS) -> Ar10Calibration:
    """Read a calibration file; CalibrationError names file:line for any bad line
    and lists the ``required`` joints that are missing."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise CalibrationError(
            f"{path}: cannot read the AR10 calibration ({exc.strerror}); "
            "run `graspapp calibrate ar10 --port PORT --out FILE`"
        ) from exc
    except UnicodeDecodeError as exc:
        line = path.read_bytes()[:exc.start].count(b"\n") + 1
        raise CalibrationError(
            f"{path}:{line}: not a text file (byte 0x{exc.object[exc.start]:02x} is not UTF-8); an AR10 "
            "calibration is text: run `graspapp calibrate ar10 --port PORT --out FILE`"
        ) from None
    joints: dict[int, JointFit] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        content = line.split("#", 1)[0].strip()
        if not content:
            continue
        where = f"{path}:{number}"
        fields = content.split()
        if len(fields) != 3:
            raise CalibrationError(f"{where}: expected 'joint intercept slope', found {len(fields)} fields")
        try:
            joint = int(fields[0])
            intercept, slope = float(fields[1]), float(fields[2])
        except ValueError:
            raise CalibrationError(f"{where}: {content!r} is not 'joint(int) intercept slope'") from None
        if not 0 <= joint < AR10_JOINT_COUNT:
            raise CalibrationError(f"{where}: joint {joint} is outside 0..{AR10_JOINT_COUNT - 1}")
        if joint in joints:
            raise CalibrationError(f"{where}: joint {joint} is listed twice")
        if not (np.isfinite(intercept) and np.isfinite(slope)) or slope == 0:
            raise CalibrationError(f"{where}: intercept and slope must be finite and the slope non-zero")
        joints[joint] = JointFit(intercept, slope)
    calibration = Ar10Calibration(joints)
    missing = calibration.missing(required)
    if missing:
        raise CalibrationError(f"{path}: no calibration for joint(s) {missing}; recalibrate them")
    return calibration
